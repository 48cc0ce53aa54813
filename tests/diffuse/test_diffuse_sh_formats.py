"""Filament sh.txt and three.js LightProbe exports (relightviewer.diffuse.sh_formats)."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.diffuse.sh import sh_evaluate, sh_irradiance_coeffs, sh_project
from relightviewer.diffuse.sh_formats import (
    filament_coeffs,
    filament_sh_text,
    filament_to_radiance,
    read_filament_sh,
    read_threejs_lightprobe,
    threejs_lightprobe,
    write_filament_sh,
    write_threejs_lightprobe,
)
from relightviewer.errors import FormatError
from relightviewer.imageio import write_image
from relightviewer.probe.layouts import cube_directions, cube_solid_angles, latlong_directions


def _probe(h=128):
    """A smooth probe with every order-≤2 term, so that each sign and axis is pinned."""
    d = latlong_directions(h)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    base = 2.0 + 0.7 * x + 0.5 * y + 0.3 * z + 0.4 * x * y + 0.25 * y * z + 0.35 * x * z + 0.2 * (x * x - y * y)
    return np.stack([base, 0.8 * base + 0.1 * z, 1.1 * base - 0.2 * x], axis=-1).astype(np.float32)


def _cmgen_sh_txt(latlong, dim=64):
    """cmgen's path for an equirectangular input, re-done with numpy from its source (not from
    the module under test): equirectangularToCubemap (centre +Z, column from atan2(x, z), row
    from asin(y)), mirrorCubemap (texel N ← source (−N.x, N.y, N.z)), then
    computeIrradianceSH3Bands (A_k = c_l/π²/4 · {1, 3, 3, 3, 15, 15, 5/4, 15, 15/4})."""
    h, w = latlong.shape[:2]
    n = cube_directions(dim)  # the GL face table: cmgen's Cubemap::getAddressFor is the same
    s = n * np.array([-1.0, 1.0, 1.0])  # mirrored
    xf = np.arctan2(s[..., 0], s[..., 2]) / math.pi
    yf = np.arcsin(np.clip(s[..., 1], -1, 1)) * 2 / math.pi
    col = ((xf + 1) * 0.5 * (w - 1)).astype(int)
    row = ((1 - yf) * 0.5 * (h - 1)).astype(int)
    color = latlong[row, col].astype(np.float64) * cube_solid_angles(dim)[..., None]
    c0, c1, c2 = math.pi, 2 * math.pi / 3, math.pi / 4
    k = 1 / math.pi**2
    a = [k / 4 * c0, k / 4 * 3 * c1, k / 4 * 3 * c1, k / 4 * 3 * c1, k / 4 * 15 * c2, k / 4 * 15 * c2,
         k / 16 * 5 * c2, k / 4 * 15 * c2, k / 16 * 15 * c2]
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    polys = [np.ones_like(x), y, z, x, y * x, y * z, 3 * z * z - 1, z * x, x * x - y * y]
    return np.array([(color * (ak * p)[..., None]).reshape(-1, 3).sum(axis=0) for ak, p in zip(a, polys)])


def test_filament_matches_cmgens_own_procedure():
    ll = _probe()
    ours = filament_coeffs(sh_project(ll, 2))
    theirs = _cmgen_sh_txt(ll)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=0.01 * np.abs(theirs).max())
    # every coefficient's sign agrees (the frame: a 180° turn about +Y)
    big = np.abs(theirs) > 0.05 * np.abs(theirs).max()
    assert np.all(np.sign(ours[big]) == np.sign(theirs[big]))


def test_filament_text_is_cmgens_format_and_round_trips(tmp_path):
    c = sh_project(_probe(32), 4)
    text = write_filament_sh(tmp_path / "sh.txt", c)
    lines = text.splitlines()
    names = ["L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22"]
    assert len(lines) == 9
    for line, name in zip(lines, names):
        assert re.fullmatch(r"\( *-?\d+\.\d{15}, +-?\d+\.\d{15}, +-?\d+\.\d{15}\); // " + re.escape(name)
                            + ", irradiance, pre-scaled base", line), line
        assert len(line.split(";")[0]) == 1 + 3 * 18 + 2 * 2 + 1  # %18.15f ×3, ", " ×2, parentheses
    f = read_filament_sh(tmp_path / "sh.txt")
    np.testing.assert_allclose(f, filament_coeffs(c), atol=1e-15)
    np.testing.assert_allclose(filament_to_radiance(f), c[:9], rtol=1e-12, atol=1e-13)


def test_filament_white_furnace_is_one():
    """Radiance 1 everywhere: E = π, so Filament's E/π series is exactly 1 (L00 = 1, rest 0)."""
    f = filament_coeffs(sh_project(np.ones((16, 32, 3), np.float32), 2))
    np.testing.assert_allclose(f[0], 1.0, rtol=1e-12)
    np.testing.assert_allclose(f[1:], 0.0, atol=1e-12)
    assert filament_sh_text(sh_project(np.ones((4, 8, 3)), 2)).startswith("( 1.000000000000000,")


def _three_get_at(sh, d):
    """three.js SphericalHarmonics3.getAt (constants as in its source)."""
    x, y, z = d
    c = np.asarray(sh).reshape(9, 3)
    return (c[0] * 0.282095 + c[1] * 0.488603 * y + c[2] * 0.488603 * z + c[3] * 0.488603 * x
            + c[4] * 1.092548 * (x * y) + c[5] * 1.092548 * (y * z) + c[6] * 0.315392 * (3.0 * z * z - 1.0)
            + c[7] * 1.092548 * (x * z) + c[8] * 0.546274 * (x * x - y * y))


def _three_irradiance_at(sh, d):
    """three.js SphericalHarmonics3.getIrradianceAt."""
    x, y, z = d
    c = np.asarray(sh).reshape(9, 3)
    return (c[0] * 0.886227 + c[1] * 2.0 * 0.511664 * y + c[2] * 2.0 * 0.511664 * z + c[3] * 2.0 * 0.511664 * x
            + c[4] * 2.0 * 0.429043 * x * y + c[5] * 2.0 * 0.429043 * y * z + c[6] * (0.743125 * z * z - 0.247708)
            + c[7] * 2.0 * 0.429043 * x * z + c[8] * 0.429043 * (x * x - y * y))


def test_threejs_lightprobe_evaluates_to_our_irradiance(tmp_path):
    c = sh_project(_probe(64), 2)
    doc = write_threejs_lightprobe(tmp_path / "probe.json", c, name="park")
    assert doc["object"]["type"] == "LightProbe" and len(doc["object"]["sh"]) == 27
    assert doc["metadata"]["type"] == "Object" and doc["object"]["name"] == "park"
    rng = np.random.default_rng(2)
    dirs = rng.normal(size=(20, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    e_ours = sh_evaluate(sh_irradiance_coeffs(c), dirs)
    l_ours = sh_evaluate(c, dirs)
    for d, e, radiance in zip(dirs, e_ours, l_ours):
        np.testing.assert_allclose(_three_irradiance_at(doc["object"]["sh"], d), e, rtol=2e-5, atol=1e-6)
        np.testing.assert_allclose(_three_get_at(doc["object"]["sh"], d), radiance, rtol=2e-5, atol=1e-6)
    np.testing.assert_allclose(read_threejs_lightprobe(tmp_path / "probe.json"), c, rtol=1e-15)
    (tmp_path / "obj.json").write_text(json.dumps(dict(doc["object"], intensity=2.0)))
    np.testing.assert_allclose(read_threejs_lightprobe(tmp_path / "obj.json"), 2 * c, rtol=1e-15)


def test_windows_apply_to_the_exported_bands():
    c = sh_project(_probe(32), 4)
    hann = threejs_lightprobe(c, "hann")["object"]["sh"]
    w = 0.5 * (1 + np.cos(np.pi * np.array([0, 1, 1, 1, 2, 2, 2, 2, 2]) / 3))  # Hann width order+1 = 3
    np.testing.assert_allclose(np.reshape(hann, (9, 3)), c[:9] * w[:, None], rtol=1e-12)
    np.testing.assert_allclose(filament_coeffs(c, "hann"), filament_coeffs(c[:9] * w[:, None]), rtol=1e-12)


def test_bad_engine_files_refused(tmp_path):
    (tmp_path / "short.txt").write_text("( 1.0, 2.0, 3.0); // L00\n")
    with pytest.raises(FormatError, match="9 coefficient lines"):
        read_filament_sh(tmp_path / "short.txt")
    (tmp_path / "junk.txt").write_text("hello\n")
    with pytest.raises(FormatError, match="not a Filament"):
        read_filament_sh(tmp_path / "junk.txt")
    (tmp_path / "p.json").write_text(json.dumps({"object": {"type": "Mesh"}}))
    with pytest.raises(FormatError, match="LightProbe"):
        read_threejs_lightprobe(tmp_path / "p.json")


@pytest.mark.parametrize("layout", ["latlong", "angular"])
def test_probe_diffuse_sh_format_cli(tmp_path, layout):
    ll = _probe(32)
    if layout == "angular":
        from relightviewer.probe.convert import convert_probe

        img = convert_probe(ll, "latlong", "angular", size=96)
    else:
        img = ll
    src = tmp_path / f"sky_{layout}.exr"
    write_image(src, img)
    assert main(["probe", "diffuse", str(src), "--from", layout, "--sh-out", str(tmp_path / "sh.txt"),
                 "--sh-format", "filament", "-q"]) == 0
    assert main(["probe", "diffuse", str(src), "--from", layout, "--sh-out", str(tmp_path / "three.json"),
                 "--sh-format", "threejs", "-q"]) == 0
    assert main(["probe", "diffuse", str(src), "--from", layout, "--sh-out", str(tmp_path / "ours.json"),
                 "-q"]) == 0
    ours = np.asarray(json.loads((tmp_path / "ours.json").read_text())["radiance"])
    np.testing.assert_allclose(read_filament_sh(tmp_path / "sh.txt"), filament_coeffs(ours), atol=1e-14)
    np.testing.assert_allclose(read_threejs_lightprobe(tmp_path / "three.json"), ours, rtol=1e-12)
    with pytest.raises(SystemExit) as exit_info:  # argparse refuses it: one line, exit 2
        main(["probe", "diffuse", str(src), "--sh-out", str(tmp_path / "x"), "--sh-format", "unity"])
    assert exit_info.value.code == 2 and not (tmp_path / "x").exists()
