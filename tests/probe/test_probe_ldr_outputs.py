"""8-bit outputs of the probe commands are tone-mapped with an exposure, never clipped (#16 §4, #17 item 3).

Every PNG written by ``probe convert``, ``diffuse``, ``glossy``, ``blend``, ``mirrorball`` and
``stitch`` must equal the GPU's tone mapping
(:func:`relightviewer.render.tonemap.tonemap_reference`) of the linear data the same command
writes as PFM (float32, stored as it is), to ±1 code, with the exposure the command says it
used; a sky with a bright sun keeps < 1 % of its pixels at 255 by default, where clipping
linear values burns out most of them.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.exposure import key_value_exposure
from relightviewer.imageio import read_image, read_ldr, write_image
from relightviewer.render.tonemap import tonemap_reference


@pytest.fixture(scope="module")
def sunny(tmp_path_factory):
    """A 64x32 lat-long sky (0.6 .. 3 above the horizon, ground 0.08) with a 2x2 sun of 5e4."""
    d = tmp_path_factory.mktemp("ldr")
    h, w = 32, 64
    v = (np.arange(h) + 0.5) / h
    sky = np.where(v < 0.5, 3.0 - 4.8 * v, 0.08)[:, None, None] * np.array([0.8, 0.95, 1.2])
    probe = np.broadcast_to(sky, (h, w, 3)).astype(np.float32).copy()
    probe += (0.1 * np.sin(np.arange(w) / 5.0))[None, :, None].astype(np.float32) * (v < 0.5)[:, None, None]
    probe[6:8, 40:42] = 5e4
    path = d / "sunny.pfm"
    write_image(path, probe)
    return d, path, probe


def _codes(path) -> np.ndarray:
    return read_ldr(path).codes.astype(np.int16)


def _auto(image) -> float:
    image = np.asarray(image)
    return key_value_exposure(image.reshape(-1, image.shape[-2], 3)).exposure


def _said_exposure(text: str) -> float:
    found = re.findall(r"exposure ([+-]\d+\.\d\d) EV", text)
    assert found, text
    return float(found[-1])


def _close(png, expected) -> None:
    diff = np.abs(_codes(png) - expected.astype(np.int16))
    assert diff.max() <= 1, (png, int(diff.max()))


def test_sunny_probe_png_is_tone_mapped_not_clipped(sunny, capsys):
    d, path, probe = sunny
    assert np.mean((probe >= 1.0).any(axis=-1)) > 0.3  # clipping the linear values would burn out a third
    out = d / "sky.png"
    assert main(["probe", "convert", str(path), "--to", "latlong", "-o", str(out)]) == 0
    said = capsys.readouterr().out
    codes = _codes(out)
    assert np.mean((codes == 255).any(axis=-1)) < 0.01
    exposure = _auto(probe)
    assert abs(_said_exposure(said) - exposure) < 0.006 and "reinhard" in said
    _close(out, tonemap_reference(probe, exposure, 2.2, "reinhard"))


def test_faces_share_one_exposure_and_given_options_are_used(sunny, capsys):
    d, path, _ = sunny
    assert main(["probe", "convert", str(path), "--to", "faces", "--size", "8", "-o", str(d / "f.pfm"), "-q"]) == 0
    faces = np.stack([read_image(d / f"f_{s}.pfm") for s in ("px", "nx", "py", "ny", "pz", "nz")])
    assert main(["probe", "convert", str(path), "--to", "faces", "--size", "8", "-o", str(d / "f.png")]) == 0
    exposure = _said_exposure(capsys.readouterr().out)
    assert abs(exposure - _auto(faces)) < 0.006
    for i, s in enumerate(("px", "nx", "py", "ny", "pz", "nz")):
        _close(d / f"f_{s}.png", tonemap_reference(faces[i], _auto(faces), 2.2, "reinhard"))
    out = d / "given.png"
    assert main(["probe", "convert", str(path), "--to", "latlong", "-o", str(out), "--exposure", "-2.5",
                 "--tonemap", "thesis", "--gamma", "1.8"]) == 0  # fmt: skip
    assert "exposure -2.50 EV (given)" in capsys.readouterr().out
    _close(out, tonemap_reference(read_image(path), -2.5, 1.8, "gamma"))


def test_diffuse_map_png_equals_the_tone_mapped_irradiance(sunny, capsys):
    d, path, _ = sunny
    common = ["probe", "diffuse", str(path), "--method", "sh", "--size", "8"]
    assert main([*common, "-o", str(d / "e.pfm"), "-q"]) == 0
    assert main([*common, "-o", str(d / "e.png"), "--to", "latlong", "--exposure", "auto"]) == 0
    e = read_image(d / "e.pfm")
    assert abs(_said_exposure(capsys.readouterr().out) - _auto(e)) < 0.006
    _close(d / "e.png", tonemap_reference(e, _auto(e), 2.2, "reinhard"))


def test_glossy_png_levels_share_the_probe_exposure(sunny, capsys):
    d, path, probe = sunny
    common = ["probe", "glossy", str(path), "--roughness", "0.5,1", "--size", "4"]
    assert main([*common, "-o", str(d / "g.pfm"), "-q"]) == 0
    assert main([*common, "-o", str(d / "g.png"), "--tonemap", "aces"]) == 0
    said = capsys.readouterr().out
    exposure = _auto(probe)
    assert said.count(f"exposure {exposure:+.2f} EV") == 2, said
    for r in ("0.5", "1"):
        _close(d / f"g_r{r}.png", tonemap_reference(read_image(d / f"g_r{r}.pfm"), exposure, 2.2, "aces"))


def test_blend_and_mirrorball_pngs_are_tone_mapped(sunny, capsys):
    d, path, probe = sunny
    assert main(["probe", "blend", str(path), str(path), "-w", "0.5", "-o", str(d / "b.png")]) == 0
    _close(d / "b.png", tonemap_reference(probe, _auto(probe), 2.2, "reinhard"))
    assert "tone-mapped reinhard" in capsys.readouterr().out
    ball = d / "ball.pfm"
    yy, xx = np.mgrid[0:33, 0:33]
    write_image(ball, (((xx - 16) ** 2 + (yy - 16) ** 2 <= 225)[..., None] * np.float32(2.0) + 0 * yy[..., None])
                .repeat(3, axis=-1).astype(np.float32))  # fmt: skip
    assert main(["probe", "mirrorball", str(ball), "-o", str(d / "m.pfm"), "-q"]) == 0
    assert main(["probe", "mirrorball", str(ball), "-o", str(d / "m.png"), "--exposure", "1"]) == 0
    assert "exposure +1.00 EV (given)" in capsys.readouterr().out
    _close(d / "m.png", tonemap_reference(read_image(d / "m.pfm"), 1.0, 2.2, "reinhard"))


def test_stitch_keeps_display_values_of_ldr_photos_and_tone_maps_linear_ones(tmp_path, capsys):
    yy, xx = np.mgrid[0:40, 0:40]
    fish = ((xx - 20) ** 2 + (yy - 20) ** 2 <= 18**2)[..., None] * np.array([120, 140, 160], np.uint8)
    photo = tmp_path / "fish.png"
    write_image(photo, fish.astype(np.uint8))
    args = ["probe", "stitch", str(photo), str(photo), "--circle", "20,20,18", "--circle", "20,20,18", "--no-refine"]
    assert main([*args, "-o", str(tmp_path / "s.pfm"), "-q"]) == 0
    assert main([*args, "-o", str(tmp_path / "s.png")]) == 0
    assert "no tone mapping" in capsys.readouterr().out
    linear = read_image(tmp_path / "s.pfm")
    _close(tmp_path / "s.png", np.rint(np.clip(linear, 0, 1) * 255))
    assert main([*args, "--srgb", "-o", str(tmp_path / "t.png")]) == 0
    assert "tone-mapped reinhard" in capsys.readouterr().out


def test_probe_sun_rest_png_is_tone_mapped(sunny, capsys):
    d, path, _ = sunny
    assert main(["probe", "sun", str(path), "-o", str(d / "rest.pfm"), "-q"]) == 0
    assert main(["probe", "sun", str(path), "-o", str(d / "rest.png"), "--tonemap", "agx"]) == 0
    rest = read_image(d / "rest.pfm")  # (this coarse probe's 2x2 sun is too large to be taken out)
    assert abs(_said_exposure(capsys.readouterr().out) - _auto(rest)) < 0.006
    _close(d / "rest.png", tonemap_reference(rest, _auto(rest), 2.2, "agx"))


@pytest.mark.parametrize("flag, value", [("--tonemap", "filmic"), ("--exposure", "99"), ("--exposure", "bright"),
                                         ("--gamma", "0")])
def test_bad_tone_options_are_one_line_before_any_work(sunny, capsys, flag, value):
    d, path, _ = sunny
    assert main(["probe", "convert", str(path), "--to", "latlong", "-o", str(d / "bad.png"), flag, value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("relightviewer probe convert: error: " + flag), err
    assert not (d / "bad.png").exists()


def test_false_colour_output_reports_no_clipping(sunny, capsys):
    d, path, probe = sunny
    out = d / "ev.png"
    assert main(["probe", "convert", str(path), "--to", "latlong", "-o", str(out), "--tonemap", "ev"]) == 0
    said = capsys.readouterr().out
    assert "tone-mapped ev" in said and "at 255" not in said  # its 255s are the stops' colours
    assert len(np.unique(_codes(out).reshape(-1, 3), axis=0)) > 3
