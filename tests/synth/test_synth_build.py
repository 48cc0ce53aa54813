"""The committed default scene: a fresh build reproduces it, the viewer's loader reads it, and
the end-to-end errors of the reflectance and radiance chains stay within bounds."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.errors import InputError
from relightviewer.synth.build import BuildConfig, build_assets, compare_assets, scene_document, step_files

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "default_scene"
FAST = ("meshes", "textures", "probes", "scene")


@pytest.fixture(scope="module")
def fast_build(tmp_path_factory):
    out = tmp_path_factory.mktemp("assets")
    build_assets(out, steps=FAST)
    return out


def test_committed_assets_are_complete():
    missing = [n for n in step_files() if not (ASSETS / n).is_file()]
    assert not missing, f"run `relightviewer assets build`; missing {missing}"
    total = sum((ASSETS / n).stat().st_size for n in step_files())
    assert total < 6e6  # a few MB


def test_fresh_build_matches_committed_assets(fast_build):
    assert compare_assets(ASSETS, fast_build, step_files(steps=FAST)) == []


def test_byte_identical_on_this_platform(fast_build):
    # Meshes, PNGs and probes are written by deterministic code: same bytes, not just close.
    for name in step_files(steps=("meshes", "scene")):
        assert (ASSETS / name).read_bytes() == (fast_build / name).read_bytes(), name


@pytest.mark.slow
def test_fresh_wall_chain_matches_committed(tmp_path):
    build_assets(tmp_path, steps=("walls",))
    assert compare_assets(ASSETS, tmp_path, step_files(steps=("walls",))) == []


def test_compare_detects_a_changed_file(fast_build, tmp_path):
    for name in ("scene.json", "sky_1200.hdr", "walls.obj"):
        shutil.copy(fast_build / name, tmp_path / name)
    doc = json.loads((tmp_path / "scene.json").read_text())
    doc["probes"][0]["time"] = 9.5
    (tmp_path / "scene.json").write_text(json.dumps(doc))
    from relightviewer.imageio import read_image, write_image

    sky = read_image(tmp_path / "sky_1200.hdr")
    sky[:10] *= 1.5
    write_image(tmp_path / "sky_1200.hdr", sky)
    text = (tmp_path / "walls.obj").read_text().replace("v -18.000000", "v -18.100000", 1)
    (tmp_path / "walls.obj").write_text(text)
    problems = compare_assets(fast_build, tmp_path, ["scene.json", "sky_1200.hdr", "walls.obj", "roof.obj"])
    assert len(problems) == 4 and "missing" in problems[-1]


def test_scene_json_follows_the_format_and_the_loader_reads_it():
    from relightviewer.scene import load_scene

    doc = json.loads((ASSETS / "scene.json").read_text())
    assert doc == scene_document(BuildConfig())
    scene = load_scene(ASSETS)
    names = {p.name.split(".")[0] for p in scene.parts}
    assert {"walls", "windows", "end_walls", "end_windows", "roof", "ground"} <= names
    assert set(scene.texture_sets) == {"wall", "end_wall"}
    for ts in scene.texture_sets.values():
        assert ts.radiance.shape == ts.reflectance.shape == ts.texture.shape
        assert ts.radiance.dtype == np.float32 and np.all(np.isfinite(ts.radiance))
        assert 0.0 < ts.reflectance.min() and ts.reflectance.max() < 1.5
    times = [p.time for p in scene.probes if p.time is not None]
    assert times == sorted(times) and len(scene.probes) == len(times) + 1
    assert scene.default_probe == "noon"


def test_committed_probes_keep_a_real_sun():
    from relightviewer.imageio import read_image
    from relightviewer.probe.layouts import latlong_solid_angles
    from relightviewer.synth.sky import SUN_SOLID_ANGLE, luminance

    noon = read_image(ASSETS / "sky_1200.hdr")
    assert noon.shape == (256, 512, 3) and noon.max() > 65504
    overcast = read_image(ASSETS / "sky_overcast.hdr")
    assert overcast.max() < 10.0
    # Sun energy: the disc's pixels over the sky around them, integrated, is L_sun · Ω_sun.
    lum = luminance(noon)
    y, x = np.unravel_index(np.argmax(lum), lum.shape)
    assert x in (0, 511)  # the noon sun is due south, +Z: the seam of the lat-long map
    lum = np.roll(lum, 256 - x, axis=1)
    x = 256
    om = latlong_solid_angles(256)
    box = (slice(y - 3, y + 4), slice(x - 3, x + 4))
    background = np.median(lum[box])
    from relightviewer.synth.build import BuildConfig, sky_model

    sun = luminance(sky_model(BuildConfig(), 12.0).sun_radiance)
    assert ((lum[box] - background) * om[box]).sum() / sun == pytest.approx(SUN_SOLID_ANGLE, rel=0.02)


def test_build_report_errors_are_within_bounds():
    rep = json.loads((ASSETS / "build_report.json").read_text())
    for name, wall in rep["walls"].items():
        r, h = wall["reflectance"], wall["radiance"]
        assert r["lmse"] < 0.08, name
        assert r["relative_median"] < 0.3, name
        assert h["relative_median"] < 0.05, name
        assert h["saturated_pixels"] == 0 and h["black_pixels"] == 0


def test_cli_build_and_check(tmp_path, capsys):
    out = tmp_path / "scene"
    assert main(["assets", "build", "--out", str(out), "--steps", "scene", "meshes", "-q"]) == 0
    assert (out / "scene.json").is_file() and (out / "roof.obj").is_file()
    assert main(["assets", "check", "--dir", str(out), "--steps", "scene", "-q"]) == 0
    (out / "scene.json").write_text("{}")
    assert main(["assets", "check", "--dir", str(out), "--steps", "scene", "-q"]) == 1
    assert "differs" in capsys.readouterr().out
    assert main(["assets", "check", "--dir", str(tmp_path / "nope"), "-q"]) == 2


def test_bad_steps_and_outputs(tmp_path):
    with pytest.raises(InputError, match="unknown build step"):
        build_assets(tmp_path, steps=("sky",))
    (tmp_path / "file").write_text("x")
    from relightviewer.errors import OutputError

    with pytest.raises(OutputError, match="not a folder"):
        build_assets(tmp_path / "file", steps=("scene",))


@pytest.mark.parametrize("tset", ["wall", "end_wall"])
def test_texture_set_maps_are_aligned(tset):
    """The hand-made texture, the reflectance and the radiance map of a set line up pixel for pixel:
    their edge maps correlate best at zero shift."""
    from relightviewer.imageio import read_image

    maps = [read_image(ASSETS / f"{tset}_{k}") for k in ("texture.png", "reflectance.exr", "radiance.hdr")]
    edges = []
    for m in maps:
        lum = np.log(np.maximum(m.mean(axis=-1), 1e-4))
        edges.append(np.abs(np.diff(lum, axis=1))[:-1, :] + np.abs(np.diff(lum, axis=0))[:, :-1])
    ref = edges[0] - edges[0].mean()
    for e in edges[1:]:
        e = e - e.mean()
        scores = {(dy, dx): float((ref * np.roll(e, (dy, dx), axis=(0, 1))).sum())
                  for dy in (-2, -1, 0, 1, 2) for dx in (-2, -1, 0, 1, 2)}
        assert max(scores, key=scores.get) == (0, 0)
