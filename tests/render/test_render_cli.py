"""``relightviewer render``: files written, options honoured, user errors exit 2 naming the file."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.imageio import read_image, write_image
from relightviewer.render.tonemap import tonemap_reference

pytestmark = pytest.mark.gl


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_render_default_scene_png_and_exr(tmp_path, gl_ctx):
    png, exr = tmp_path / "shot.png", tmp_path / "shot.exr"
    rc = main(["render", "-q", "-o", str(png), "--hdr-out", str(exr), "--size", "96x54",
               "--exposure", "-1", "--gamma", "2.2", "--camera", "20,10", "--wall", "compare"])
    assert rc == 0
    ldr = read_image(png)
    hdr = read_image(exr)
    assert ldr.shape == (54, 96, 3) and hdr.shape == (54, 96, 3)
    assert ldr.std() > 0.02
    # the PNG is the EXR through the thesis's equation
    codes = np.rint(ldr * 255).astype(int)
    assert np.abs(codes - tonemap_reference(hdr, -1.0, 2.2).astype(int)).max() <= 1


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_render_with_probe_and_model(tmp_path, shared_data, gl_ctx):
    house = shared_data / "models" / "family-houses"
    out = tmp_path / "house.png"
    rc = main(["render", "-q", "-o", str(out), "--size", "64x48", "--probe",
               str(shared_data / "probes" / "forest_slope_1k.hdr"), "--model", str(house / "house1_baked.obj"),
               "--texture", str(house / "house_a_bake.png"), "--camera", "45,20,40", "--tonemap", "aces"])
    assert rc == 0
    assert read_image(out).std() > 0.02


def test_render_refuses_to_overwrite_its_probe(tmp_path, capsys, gl_ctx):
    probe = tmp_path / "sky.png"
    write_image(probe, np.full((8, 16, 3), 0.5, np.float32))
    rc = main(["render", "-q", "-o", str(probe), "--probe", str(probe), "--size", "8x8"])
    assert rc == 2
    assert "sky.png" in capsys.readouterr().err


def test_render_errors_name_the_problem(tmp_path, capsys, gl_ctx):
    rc = main(["render", "-q", "-o", str(tmp_path / "x.exr")])
    assert rc == 2 and "x.exr" in capsys.readouterr().err
    rc = main(["render", "-q", "-o", str(tmp_path / "x.png"), "--model", str(tmp_path / "missing.obj")])
    assert rc == 2 and "missing.obj" in capsys.readouterr().err
    rc = main(["render", "-q", "-o", str(tmp_path / "x.png"), "--gamma", "0"])
    assert rc == 2 and "gamma" in capsys.readouterr().err
    rc = main(["render", "-q", "-o", str(tmp_path / "x.png"), "--probe-name", "nope"])
    assert rc == 2 and "nope" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["render", "-o", str(tmp_path / "x.png"), "--size", "big"])
    assert not (tmp_path / "x.png").exists()


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_render_auto_exposure_maps_the_log_average_to_the_key(tmp_path, capsys, gl_ctx):
    from relightviewer.exposure import log_average_luminance

    png, exr = tmp_path / "auto.png", tmp_path / "auto.exr"
    rc = main(["render", "-o", str(png), "--hdr-out", str(exr), "--size", "96x54", "--gamma", "2.2"])
    assert rc == 0
    err = capsys.readouterr().err
    hdr = read_image(exr)
    mean, _ = log_average_luminance(hdr)
    expected = float(np.log2(0.18 / mean))
    # the progress line names the chosen value, and the PNG is the EXR tone-mapped with it
    assert f"auto exposure {expected:+.2f} stops" in err
    codes = np.rint(read_image(png) * 255).astype(int)
    assert np.abs(codes - tonemap_reference(hdr, expected, 2.2).astype(int)).max() <= 1
    assert abs(expected) > 0.5  # the default scene's units are far from exposure 0


@pytest.mark.slow  # 1.0-1.3 s on the 2-core VM (2026-12-21)
def test_render_exposure_zero_keeps_the_unscaled_frame(tmp_path, capsys, gl_ctx):
    png, exr = tmp_path / "zero.png", tmp_path / "zero.exr"
    rc = main(["render", "-o", str(png), "--hdr-out", str(exr), "--size", "64x36", "--exposure", "0"])
    assert rc == 0
    assert "auto exposure" not in capsys.readouterr().err
    codes = np.rint(read_image(png) * 255).astype(int)
    assert np.abs(codes - tonemap_reference(read_image(exr), 0.0, 2.2).astype(int)).max() <= 1


def test_render_auto_exposure_of_a_black_frame_stays_zero(tmp_path, capsys, gl_ctx):
    probe = tmp_path / "black.exr"
    write_image(probe, np.zeros((16, 32, 3), np.float32))
    png = tmp_path / "black.png"
    rc = main(["render", "-o", str(png), "--probe", str(probe), "--size", "16x16"])
    assert rc == 0
    assert "auto exposure +0.00 stops" in capsys.readouterr().err
    assert read_image(png).max() == 0


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_render_sun_shadows_darken_the_shaded_side(tmp_path, capsys, gl_ctx):
    """The early-morning sky's low sun: with sun shadows (the default) the building's shadow on
    the ground is darker than with --no-sun-shadows, and the sunlit frame is otherwise the same scene."""
    outs = {}
    for k, flag in enumerate(((), ("--sun-shadows",), ("--no-sun-shadows",))):
        exr = tmp_path / f"m{k}.exr"
        rc = main(["render", "-o", str(tmp_path / f"m{k}.png"), "--hdr-out", str(exr), "--size", "96x54",
                   "--probe-name", "early morning", "--exposure", "0", *flag])
        assert rc == 0
        outs[flag] = (read_image(exr), capsys.readouterr().err)
    plain, shadowed = outs[("--no-sun-shadows",)][0], outs[("--sun-shadows",)][0]
    np.testing.assert_array_equal(outs[()][0], shadowed)  # on by default
    assert "no sun detected" not in outs[("--sun-shadows",)][1]
    lum = lambda im: im @ np.array([0.2126, 0.7152, 0.0722])  # noqa: E731
    ratio = lum(shadowed) / np.maximum(lum(plain), 1e-12)
    # some pixels lose the sun (shadow), some gain the sharp directional term; most stay close
    assert (ratio < 0.7).mean() > 0.01
    assert np.median(ratio) == pytest.approx(1.0, abs=0.35)


def test_render_sun_shadows_without_a_sun_says_so(tmp_path, capsys, gl_ctx):
    probe = tmp_path / "grey.exr"
    write_image(probe, np.full((16, 32, 3), 0.5, np.float32))
    rc = main(["render", "-o", str(tmp_path / "g.png"), "--probe", str(probe), "--size", "16x16", "--sun-shadows",
               "--exposure", "0"])
    assert rc == 0
    assert "no sun detected in the probe" in capsys.readouterr().err


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_render_verbose_names_the_diffuse_model_and_its_error(tmp_path, capsys, gl_ctx):
    grey = tmp_path / "grey.exr"
    write_image(grey, np.full((32, 64, 3), 0.5, np.float32))
    softbox = tmp_path / "softbox.exr"  # a bright rectangle on a dark studio: SH9 cannot hold it
    img = np.full((32, 64, 3), 0.05, np.float32)
    img[5:10, 15:25] = 20.0
    write_image(softbox, img)
    lines = {}
    for probe in (grey, softbox):
        rc = main(["render", "-q", "-v", "-o", str(tmp_path / "x.png"), "--probe", str(probe), "--size", "16x16"])
        assert rc == 0
        lines[probe.stem] = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("lighting:")]
    assert len(lines["grey"]) == 1 and "diffuse: SH9 (0.0 % off the exact irradiance" in lines["grey"][0]
    assert "no sun" in lines["grey"][0]
    assert len(lines["softbox"]) == 1 and "diffuse: exact irradiance cube 32²" in lines["softbox"][0]
    rc = main(["render", "-q", "-o", str(tmp_path / "x.png"), "--probe", str(grey), "--size", "16x16"])
    assert rc == 0 and "lighting:" not in capsys.readouterr().out  # only with -v


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_render_model_without_a_probe_is_lit_by_the_default_sky(tmp_path, capsys, gl_ctx):
    model = tmp_path / "box.obj"
    model.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n")
    rc = main(["render", "-o", str(tmp_path / "a.png"), "--hdr-out", str(tmp_path / "a.exr"), "--model", str(model),
               "--size", "32x24", "--exposure", "0", "--camera", "0,0"])
    assert rc == 0
    err = capsys.readouterr().err
    assert "lit by the default scene's sky (noon" in err
    rc = main(["render", "-q", "-o", str(tmp_path / "b.png"), "--hdr-out", str(tmp_path / "b.exr"), "--model",
               str(model), "--size", "32x24", "--exposure", "0", "--camera", "0,0", "--probe-name", "noon"])
    assert rc == 0
    a, b = read_image(tmp_path / "a.exr"), read_image(tmp_path / "b.exr")
    assert a.max() > 0.01 and np.array_equal(a, b)  # the default sky is the default scene's noon probe


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_render_ground_disc_under_a_model(tmp_path, capsys, gl_ctx):
    model = tmp_path / "box.obj"
    model.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n")
    rc = main(["render", "-q", "-o", str(tmp_path / "x.png"), "--ground", "--size", "16x16"])
    assert rc == 2 and "--ground applies to --model" in capsys.readouterr().err
    frames = {}
    for extra in ([], ["--ground"]):
        out = tmp_path / f"g{len(extra)}.exr"
        rc = main(["render", "-q", "-o", str(tmp_path / "g.png"), "--hdr-out", str(out), "--model", str(model),
                   "--size", "48x32", "--exposure", "0", "--camera", "0,30", "--no-occlusion", *extra])
        assert rc == 0
        frames[len(extra)] = read_image(out)
    # the lower part of the frame shows the sky below the horizon without the disc, grey ground with it
    assert np.abs(frames[1][-4:] - frames[0][-4:]).mean() > 0.01


def test_render_size_beyond_the_memory_budget_or_the_driver_is_one_line(tmp_path, capsys, monkeypatch, gl_ctx):
    out = tmp_path / "big.png"
    rc = main(["render", "-q", "-o", str(out), "--size", "16384x16384", "--no-occlusion"])
    err = capsys.readouterr().err
    assert rc == 2 and "render size 16384x16384 needs" in err and "Traceback" not in err
    monkeypatch.setenv("RELIGHTVIEWER_MEMORY_LIMIT", "100K")
    rc = main(["render", "-q", "-o", str(out), "--size", "64x64", "--no-occlusion"])  # 64·64·39 B = 156 KiB
    assert rc == 2 and "RELIGHTVIEWER_MEMORY_LIMIT" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.slow  # four default-scene renders: 6-12 s on the VM
def test_render_hour_and_blend_light_like_the_viewer(tmp_path, capsys, gl_ctx):
    common = ["--size", "48x32", "--exposure", "0", "--no-occlusion", "-q"]

    def frame(name, *extra):
        out = tmp_path / f"{name}.exr"
        assert main(["render", "-o", str(tmp_path / f"{name}.png"), "--hdr-out", str(out), *common, *extra]) == 0
        return read_image(out)

    noon = frame("noon", "--probe-name", "noon")
    blend0 = frame("blend0", "--blend", "noon", "overcast", "--weight", "0")
    np.testing.assert_allclose(blend0, noon, rtol=1e-5, atol=1e-6)  # weight 0 is the first probe
    morning, afternoon = frame("h9", "--hour", "9"), frame("h16", "--hour", "16")
    assert np.abs(morning - afternoon).mean() > 1e-3 * noon.mean()  # the sun moved
    for bad, message in ((["--hour", "12", "--probe-name", "noon"], "not --probe-name and --hour"),
                         (["--blend", "noon", "overcast", "--weight", "1.5"], "--weight must be between 0 and 1"),
                         (["--blend", "noon", "nope"], "no probe named 'nope'"),
                         (["--hour", "nan"], "--hour must be a finite number")):  # fmt: skip
        assert main(["render", "-o", str(tmp_path / "bad.png"), *common, *bad]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "bad.png").exists()
