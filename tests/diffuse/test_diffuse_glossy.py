"""Glossy prefiltered levels and the `probe glossy` / `probe sun` verbs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.diffuse.glossy import glossy_weight, level_sizes, prefilter_glossy
from relightviewer.errors import InputError
from relightviewer.imageio import read_image, write_image
from relightviewer.probe.layouts import direction_to_latlong, latlong_directions


@pytest.mark.parametrize("lobe", ["ggx", "phong"])
@pytest.mark.parametrize("layout", ["latlong", "cube"])
def test_white_furnace_glossy(lobe, layout):
    levels = prefilter_glossy(np.ones((32, 64, 3), np.float32), (0.5, 1.0), lobe=lobe, layout=layout, size=4)
    for level in levels:
        assert level.map.dtype == np.float32
        np.testing.assert_allclose(level.map, 1.0, rtol=1e-9)


def test_ggx_weight_matches_the_distribution():
    # w(t) = D(h) max(0, t) with (n·h)² = (1 + t)/2; at α = 1 GGX is uniform: D = 1/π
    t = np.linspace(-1, 1, 101)
    np.testing.assert_allclose(glossy_weight(t.copy(), 1.0), np.maximum(t, 0) / np.pi, atol=1e-15)
    alpha = 0.3
    nh2 = (1 + t) / 2
    d = alpha**2 / (np.pi * (nh2 * (alpha**2 - 1) + 1) ** 2)
    np.testing.assert_allclose(glossy_weight(t.copy(), alpha), d * np.maximum(t, 0), rtol=1e-12)
    # Phong: max(0, t)^(s + 1) with s = 2/α² − 2
    np.testing.assert_allclose(glossy_weight(t.copy(), 0.5, "phong"), np.maximum(t, 0) ** 7.0, rtol=1e-12)


def test_level_is_a_weighted_average_centred_on_the_sun():
    h = 64
    probe = np.full((h, 2 * h, 3), 0.5, np.float32)
    probe[20, 90] = 2e5
    sun_dir = latlong_directions(h)[20, 90]
    levels = prefilter_glossy(probe, (0.3, 0.6, 1.0), size=32)
    peaks = []
    for level in levels:
        m = level.map
        assert m.min() >= 0.5 - 1e-6 and m.max() <= 2e5  # a convex combination of the probe's values
        y, x = np.unravel_index(np.argmax(m[..., 0]), m.shape[:2])
        px, py = direction_to_latlong(sun_dir, 32)
        assert abs(x + 0.5 - float(px)) <= 1.5 and abs(y + 0.5 - float(py)) <= 1.5
        peaks.append(m.max())
    assert peaks[0] > peaks[1] > peaks[2]  # rougher: wider and dimmer


def test_level_sizes_follow_the_lobe():
    sizes = [level_sizes(r, 512) for r in (0.1, 0.25, 0.5, 1.0)]
    assert [s[0] for s in sizes] == sorted((s[0] for s in sizes), reverse=True)
    assert all(8 <= o <= 128 and 16 <= s <= 512 for o, s in sizes)


def test_glossy_bad_input():
    with pytest.raises(InputError, match="roughness"):
        prefilter_glossy(np.ones((8, 16, 3), np.float32), 0.0)
    with pytest.raises(InputError, match="lobe"):
        prefilter_glossy(np.ones((8, 16, 3), np.float32), 0.5, lobe="beckmann")
    with pytest.raises(InputError, match=r"probe: 384 non-finite values \(NaN or inf\)"):
        prefilter_glossy(np.full((8, 16, 3), np.inf, np.float32), 0.5)


def test_glossy_scans_the_probe_once_for_all_levels(monkeypatch):
    import relightviewer.validate as V

    scans = []
    real = V._count_nonfinite
    monkeypatch.setattr(V, "_count_nonfinite", lambda a: scans.append(a.shape) or real(a))
    prefilter_glossy(np.ones((16, 32, 3), np.float32), [0.5, 1.0], size=4)
    assert scans == [(16, 32, 3)]


def test_probe_glossy_cli(tmp_path):
    src = tmp_path / "p.hdr"
    write_image(src, np.ones((16, 32, 3), np.float32))
    out = tmp_path / "g.exr"
    assert main(["probe", "glossy", str(src), "-o", str(out), "--roughness", "0.5,1", "--size", "4", "-q"]) == 0
    for r in ("0.5", "1"):
        np.testing.assert_allclose(read_image(tmp_path / f"g_r{r}.exr"), 1.0, rtol=1e-6)
    assert main(["probe", "glossy", str(src), "-o", str(out), "--roughness", "x"]) == 2
    assert main(["probe", "glossy", str(src), "-o", str(out), "--roughness", "1.5"]) == 2


def test_probe_sun_cli(tmp_path, capsys):
    probe = np.full((64, 128, 3), 0.2, np.float32)
    probe[10, 40] = 3e5
    src = tmp_path / "s.exr"
    write_image(src, probe)
    js, rest = tmp_path / "sun.json", tmp_path / "rest.exr"
    assert main(["probe", "sun", str(src), "--json", str(js), "-o", str(rest)]) == 0
    assert "elevation" in capsys.readouterr().out
    doc = json.loads(js.read_text())
    assert doc["sun"]["pixels"] == 1 and doc["sun"]["peak_luminance"] > 65504
    np.testing.assert_allclose(np.linalg.norm(doc["sun"]["direction"]), 1.0)
    assert read_image(rest).max() < 1.0
    flat = tmp_path / "flat.hdr"
    write_image(flat, np.ones((8, 16, 3), np.float32))
    assert main(["probe", "sun", str(flat), "--json", str(tmp_path / "none.json"), "-q"]) == 0
    assert json.loads((tmp_path / "none.json").read_text())["sun"] is None
    assert main(["probe", "sun", str(src), "-o", str(src)]) == 2
