"""``relightviewer hdr tonemap``: the task gives the GPU tone mappers' codes (±1, rendered through GL),
auto exposure is the viewer's key value, options are range-checked, bad files give one line."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.errors import OptionError, RelightError
from relightviewer.imageio import read_image, write_image
from relightviewer.tasks.tonemap import OPERATORS, TonemapOptions, run_tonemap, tonemap_array


def _hdr_ramp() -> np.ndarray:
    """1e-6 .. 1e6 (and 0) in every channel, shuffled across channels: (24, 40, 3) float32."""
    v = np.concatenate([[0.0], np.logspace(-6, 6, 24 * 40 - 1)]).astype(np.float32)
    rng = np.random.default_rng(3)
    return np.stack([v, rng.permutation(v), rng.permutation(v)], axis=-1).reshape(24, 40, 3)


@pytest.fixture(scope="module")
def gl_renderer():
    try:
        from relightviewer.render.headless import create_headless_context

        ctx = create_headless_context()
    except Exception as exc:  # no EGL: skip, not fail
        pytest.skip(f"no EGL OpenGL context: {exc}")
    from relightviewer.render.view import SceneView

    view = SceneView(ctx, sh_window=None)
    yield view.renderer
    view.release()
    ctx.release()


def test_operators_are_the_gpu_variants():
    from relightviewer.render.settings import TONEMAPS

    assert OPERATORS == tuple(TONEMAPS)


@pytest.mark.gl
@pytest.mark.parametrize("op", [*OPERATORS, "thesis"])
@pytest.mark.parametrize("exposure, gamma", [(-12.0, 2.2), (0.0, 1.0), (3.5, 2.2), (17.0, 0.45)])
def test_task_output_equals_the_gpu_within_one_code(tmp_path, gl_renderer, op, exposure, gamma):
    """The written PNG against the shader the viewer draws with (RenderSettings.tonemap)."""
    from relightviewer.render import RenderSettings

    hdr = _hdr_ramp()
    src = tmp_path / "in.exr"
    write_image(src, hdr)
    hdr = read_image(src)
    out = tmp_path / "out.png"
    res = run_tonemap(TonemapOptions(input=src, output=out, op=op, exposure=exposure, gamma=gamma))
    png = np.asarray(read_image(out) * 255 + 0.5, dtype=np.uint8)
    np.testing.assert_array_equal(png, res.ldr)
    gpu = gl_renderer.tonemap_image(hdr, RenderSettings(exposure=exposure, gamma=gamma, tonemap=res.op))
    diff = np.abs(gpu.astype(int) - res.ldr.astype(int))
    assert diff.max() <= 1, (op, exposure, gamma)
    assert (diff > 0).mean() < 0.05
    if exposure <= 3.5:  # the ramp spans the codes (at +17 EV everything is near white)
        assert res.ldr.min() < 64 and res.ldr.max() > 192


@pytest.mark.gl
def test_auto_exposure_equals_the_gpu_too(tmp_path, gl_renderer):
    from relightviewer.exposure import key_value_exposure
    from relightviewer.render import RenderSettings

    hdr = _hdr_ramp() * np.float32(1e-3)
    src = tmp_path / "in.exr"
    write_image(src, hdr)
    hdr = read_image(src)
    res = run_tonemap(TonemapOptions(input=src, op="aces"))
    assert res.auto and res.exposure == pytest.approx(key_value_exposure(hdr).exposure)
    gpu = gl_renderer.tonemap_image(hdr, RenderSettings(exposure=res.exposure, gamma=2.2, tonemap="aces"))
    assert np.abs(gpu.astype(int) - res.ldr.astype(int)).max() <= 1


def test_thesis_equation_by_hand(tmp_path):
    src = tmp_path / "p.hdr"
    write_image(src, np.array([[[0.5, 1.0, 4.0]]], np.float32))
    res = run_tonemap(TonemapOptions(input=src, op="thesis", exposure=-2.0, gamma=2.0))
    np.testing.assert_array_equal(res.ldr[0, 0], np.rint(np.clip(255 * (np.array([0.5, 1.0, 4.0]) / 4) ** 0.5,
                                                                 0, 255)))
    assert res.op == "gamma" and not res.auto


def test_chunks_do_not_change_the_result(monkeypatch):
    import relightviewer.tasks.tonemap as tm

    hdr = _hdr_ramp()
    whole = tonemap_array(hdr, 1.0, 2.2, "agx")
    monkeypatch.setattr(tm, "CHUNK_PIXELS", 7 * 40 + 3)
    np.testing.assert_array_equal(tonemap_array(hdr, 1.0, 2.2, "agx"), whole)


def test_cli_writes_the_picture_and_reports(tmp_path, capsys):
    src = tmp_path / "r.hdr"
    write_image(src, _hdr_ramp())
    out = tmp_path / "r.png"
    assert main(["hdr", "tonemap", str(src), "-o", str(out), "--op", "reinhard", "-q"]) == 0
    line = capsys.readouterr().out
    assert "reinhard" in line and "(auto, log-average luminance" in line and "clipped at 255" in line
    assert read_image(out).shape == (24, 40, 3)
    assert main(["hdr", "tonemap", str(src), "-o", str(out), "--exposure", "-1.5", "--gamma", "1.8", "-q"]) == 0
    assert "exposure -1.50 EV (given), gamma 1.8" in capsys.readouterr().out


def test_black_image_keeps_exposure_zero(tmp_path):
    src = tmp_path / "black.hdr"
    write_image(src, np.zeros((4, 5, 3), np.float32))
    res = run_tonemap(TonemapOptions(input=src))
    assert res.auto and res.exposure == 0.0 and res.log_average is None and res.ldr.max() == 0
    assert "the image is black" in res.summary()


def test_non_finite_pixels_are_repaired_with_a_warning(tmp_path, monkeypatch):
    """NaN shows black, +Inf saturates (an EXR may hold them; our writers refuse to make one)."""
    import relightviewer.imageio
    from relightviewer.hdr import HdrWarning

    hdr = np.full((3, 4, 3), 0.2, np.float32)
    hdr[0, 0] = np.nan
    hdr[1, 1, 0] = np.inf
    hdr[2, 2] = 1e30
    src = tmp_path / "nan.exr"
    src.write_bytes(b"")
    monkeypatch.setattr(relightviewer.imageio, "read_image", lambda path: hdr.copy())
    with pytest.warns(HdrWarning, match="2 pixel"):
        res = run_tonemap(TonemapOptions(input=src, exposure=0.0))
    assert res.repaired == 2 and tuple(res.ldr[0, 0]) == (0, 0, 0) and res.ldr[1, 1, 0] == 255
    assert tuple(res.ldr[2, 2]) == (255, 255, 255)
    assert res.ldr[0, 1, 0] == tonemap_array(hdr[:1, 1:2], 0, 2.2, "gamma")[0, 0, 0]


@pytest.mark.parametrize("argv, text", [
    (["--op", "filmic"], "--op 'filmic': must be one of"),
    (["--exposure", "bright"], "--exposure 'bright': not a number"),
    (["--exposure", "nan"], "--exposure nan: must be 'auto' or stops"),
    (["--exposure", "100"], "--exposure 100"),
    (["--gamma", "0"], "--gamma 0"),
    (["--gamma", "inf"], "--gamma inf"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, argv, text):
    src = tmp_path / "r.hdr"
    write_image(src, _hdr_ramp())
    assert main(["hdr", "tonemap", str(src), "-o", str(tmp_path / "o.png"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0], err
    assert not (tmp_path / "o.png").exists()


@pytest.mark.parametrize("inp, out, text", [
    ("r.png", "o.png", "needs a linear HDR image"),
    ("r.hdr", "o.hdr", "8-bit image"),
    ("r.hdr", "nodir/o.png", "does not exist"),
    ("r.hdr", "r.hdr", "8-bit image"),
    ("missing.hdr", "o.png", "missing.hdr"),
    ("corrupt.hdr", "o.png", "corrupt.hdr"),
])
def test_bad_files_exit_2_with_one_line(tmp_path, capsys, inp, out, text):
    write_image(tmp_path / "r.hdr", _hdr_ramp())
    write_image(tmp_path / "r.png", np.zeros((4, 4, 3), np.uint8))
    (tmp_path / "corrupt.hdr").write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 10 +X 10\n\x02\x02")
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["hdr", "tonemap", str(tmp_path / inp), "-o", str(tmp_path / out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0] and "Traceback" not in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_options_refuse_an_output_on_the_input(tmp_path):
    with pytest.raises(OptionError):
        TonemapOptions(input=tmp_path / "a.hdr", op="nope")
    (tmp_path / "a.hdr").write_bytes(b"")
    (tmp_path / "link.png").symlink_to(tmp_path / "a.hdr")
    with pytest.raises(RelightError, match="overwrite an input"):
        TonemapOptions(input=tmp_path / "a.hdr", output=tmp_path / "link.png")
