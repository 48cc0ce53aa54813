"""Background strength, blur and opacity, and environment strength, read back from EGL frames.

* background strength 2 doubles the linear background, and leaves the model as it was;
* environment strength 0 leaves only the split-off sun on the model (diffuse ``ρ/π·cos θ·E_sun``,
  black where the sun does not reach, a mirror black), and the model is linear in it;
* blur > 0 lowers the background's high frequencies, from the probe's glossy levels where it
  has them (blur 1 reads the roughest level exactly), and keeps the sun's energy in a lobe;
* opacity 0 gives alpha 0 where no model is (255 on the model), also after a tone-mapping-only
  change, and ``render --background-opacity`` writes that alpha into the PNG.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.lighting.probes import split_probe_sun
from relightviewer.probe.layouts import latlong_directions
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.background import sun_lobe_exponent
from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

ALBEDO = (0.7, 0.6, 0.5)
SUN_DIR = np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)  # 45° up, towards +Z (behind the default camera)
SUN_RADIUS = np.radians(2.0)


def _sunny_probe(smooth_fn) -> np.ndarray:
    d = latlong_directions(128)
    sky = 0.5 * smooth_fn(d)
    sky[(d @ SUN_DIR) >= np.cos(SUN_RADIUS)] += (4000.0, 3600.0, 3000.0)
    return sky.astype(np.float32)


def _checker_probe() -> np.ndarray:
    """High frequencies everywhere: 4-pixel checks of 0.2 and 1.8 (mean 1) on a 64x128 lat-long."""
    y, x = np.mgrid[0:64, 0:128]
    v = np.where(((y // 4) + (x // 4)) % 2 == 0, 0.2, 1.8)
    return np.repeat(v[..., None], 3, axis=2).astype(np.float32)


def _wall(material: Material, normal_z: float = 1.0) -> Scene:
    """A 2 m square in the plane z = 0 facing +Z (or −Z), centred in the default view."""
    if normal_z > 0:
        return Scene("wall", [quad("wall", (-1, -1, 0), (2, 0, 0), (0, 2, 0), material)])
    return Scene("wall", [quad("wall", (1, -1, 0), (-2, 0, 0), (0, 2, 0), material)])


CAM = OrbitCamera(azimuth=0.0, elevation=0.0, distance=6.0, target=(0.0, 0.0, 0.0), fov_y=40.0)
W = H = 40
CENTRE = (slice(16, 24), slice(16, 24))  # on the wall
CORNER = (slice(0, 4), slice(0, 4))      # background only


def _high_frequency(img: np.ndarray) -> float:
    """Mean absolute difference between horizontal and vertical neighbours."""
    return float(np.abs(np.diff(img, axis=0)).mean() + np.abs(np.diff(img, axis=1)).mean())


def test_background_strength_scales_the_background_not_the_model(view, smooth_probe):
    view.set_scene(_wall(Material("m", "diffuse", albedo=ALBEDO)))
    view.lighting.set_probe("smooth", smooth_probe)
    frames = {}
    for k in (1.0, 2.0, 0.0):
        view.render(CAM, RenderSettings(background_strength=k), W, H)
        frames[k] = view.read_hdr().astype(np.float64)
    np.testing.assert_allclose(frames[2.0][CORNER], 2.0 * frames[1.0][CORNER], rtol=1e-6)
    assert frames[0.0][CORNER].max() == 0.0
    assert frames[1.0][CORNER].min() > 0.1
    np.testing.assert_array_equal(frames[2.0][CENTRE], frames[1.0][CENTRE])  # the light did not change


def test_environment_strength_zero_leaves_only_the_sun(view, smooth_fn):
    probe = _sunny_probe(smooth_fn)
    _, _, sun = split_probe_sun(probe, "latlong", window=None)
    view.lighting.set_probe("sunny", probe)
    n = np.array([0.0, 0.0, 1.0])
    expected = np.asarray(ALBEDO) / np.pi * float(n @ sun.direction) * np.asarray(sun.irradiance)
    frames = {}
    view.set_scene(_wall(Material("m", "diffuse", albedo=ALBEDO)))
    for k in (0.0, 1.0, 2.0):
        view.render(CAM, RenderSettings(env_strength=k, occlusion=False), W, H)
        assert view.last_lighting["sun"] is True
        frames[k] = view.read_hdr().astype(np.float64)
    lit = frames[0.0][CENTRE].reshape(-1, 3)
    np.testing.assert_allclose(lit, np.broadcast_to(expected, lit.shape), rtol=2e-3)
    # the environment's share is linear in the strength; the background does not follow it
    np.testing.assert_allclose(frames[2.0][CENTRE] - frames[0.0][CENTRE],
                               2.0 * (frames[1.0][CENTRE] - frames[0.0][CENTRE]), rtol=1e-4, atol=1e-4)
    assert (frames[1.0][CENTRE] - frames[0.0][CENTRE]).min() > 0.01
    np.testing.assert_array_equal(frames[0.0][CORNER], frames[1.0][CORNER])
    # a wall the sun does not reach (facing -Z, the sun towards +Z) is black without the
    # environment; a mirror reflecting the sky away from the sun keeps only its sunlit diffuse
    # part (1 - F)·albedo/π·cos θ·E_sun, F = f0 head-on
    view.set_scene(_wall(Material("m", "diffuse", albedo=ALBEDO), normal_z=-1.0))
    view.render(OrbitCamera(azimuth=180.0, elevation=0.0, distance=6.0, target=(0, 0, 0), fov_y=40.0),
                RenderSettings(env_strength=0.0, occlusion=False), W, H)
    assert view.read_hdr()[CENTRE].max() == 0.0
    view.set_scene(_wall(Material("mirror", "mirror", albedo=(0.5,) * 3, f0=(0.9,) * 3)))
    view.render(CAM, RenderSettings(env_strength=0.0, occlusion=False), W, H)
    under = 0.1 * 0.5 / np.pi * float(n @ sun.direction) * np.asarray(sun.irradiance)
    lit = view.read_hdr()[CENTRE].reshape(-1, 3)
    np.testing.assert_allclose(lit, np.broadcast_to(under, lit.shape), rtol=2e-3)
    view.render(CAM, RenderSettings(env_strength=1.0, occlusion=False), W, H)
    assert (view.read_hdr()[CENTRE].reshape(-1, 3) - under).min() > 0.05  # the reflected sky


def test_blur_lowers_the_backgrounds_high_frequencies(view):
    view.lighting.set_probe("checks", _checker_probe())
    cam = OrbitCamera(azimuth=10.0, elevation=5.0, distance=5.0, target=(0, 0, 0), fov_y=90.0)
    hf, means = {}, {}
    for blur in (0.0, 0.3, 0.7):
        view.render(cam, RenderSettings(show_model=False, background_blur=blur), 64, 48)
        lum = view.read_hdr().astype(np.float64).mean(axis=2)
        hf[blur], means[blur] = _high_frequency(lum), lum.mean()
    assert hf[0.3] < 0.5 * hf[0.0], hf
    assert hf[0.7] < 0.5 * hf[0.3], hf
    for blur in (0.3, 0.7):  # blurring moves light around, it does not add or remove much
        assert abs(means[blur] / means[0.0] - 1) < 0.15, means


def test_blur_reads_the_glossy_levels(view):
    """With two glossy levels (the checks, a constant 0.75) blur 1 shows the roughest level
    exactly and blur 0.5 halfway between the two."""
    checks = _checker_probe()
    view.lighting.set_probe("checks", checks, glossy_levels=[checks, np.full_like(checks, 0.75)])
    cam = OrbitCamera(azimuth=-30.0, elevation=10.0, distance=5.0, target=(0, 0, 0), fov_y=60.0)
    frames = {}
    for blur in (0.0, 0.5, 1.0):
        view.render(cam, RenderSettings(show_model=False, background_blur=blur), 32, 24)
        frames[blur] = view.read_hdr().astype(np.float64)
    np.testing.assert_allclose(frames[1.0], 0.75, rtol=1e-6)
    np.testing.assert_allclose(frames[0.5], 0.5 * frames[0.0] + 0.5 * 0.75, rtol=1e-3, atol=1e-3)


def test_blurred_sun_keeps_its_energy_in_a_lobe(view, smooth_fn):
    for blur, radius in ((0.3, SUN_RADIUS), (1.0, SUN_RADIUS), (0.01, SUN_RADIUS)):
        s = sun_lobe_exponent(blur, radius)
        t = np.linspace(0.0, np.pi / 2, 200001)
        energy = np.trapezoid((s + 1) / (2 * np.pi) * np.cos(t) ** s * np.sin(t) * 2 * np.pi, t)
        assert abs(energy - 1.0) < 1e-3, (blur, s, energy)
    assert sun_lobe_exponent(1.0, SUN_RADIUS) == 0.0
    assert sun_lobe_exponent(0.01, SUN_RADIUS) == pytest.approx(2 / SUN_RADIUS**2 - 2)  # never below the disc
    probe = _sunny_probe(smooth_fn)
    view.lighting.set_probe("sunny", probe)
    look = OrbitCamera(azimuth=180.0, elevation=-45.0, distance=5.0, target=(0, 0, 0), fov_y=40.0)  # at the sun
    frames = {}
    for blur in (0.0, 0.3):
        view.render(look, RenderSettings(show_model=False, background_blur=blur), 41, 41)
        assert view.last_lighting["sun"] is True
        frames[blur] = view.read_hdr().astype(np.float64).mean(axis=2)
    sharp, soft = frames[0.0], frames[0.3]
    assert sharp[20, 20] > 1000 and soft[20, 20] < 0.5 * sharp[20, 20]
    ring = soft[20, 28], sharp[20, 28]  # ~8° from the sun: outside the disc, inside the lobe
    assert ring[0] > 3 * ring[1], ring


def test_opacity_zero_is_alpha_zero_where_no_model_is(view, smooth_probe):
    view.set_scene(_wall(Material("m", "diffuse", albedo=ALBEDO)))
    view.lighting.set_probe("smooth", smooth_probe)
    view.render(CAM, RenderSettings(), W, H)
    opaque = view.renderer.read_ldr()
    assert opaque.shape == (H, W, 3)
    settings = RenderSettings(background_opacity=0.0)
    view.render(CAM, settings, W, H)
    rgba = view.renderer.read_ldr()
    assert rgba.shape == (H, W, 4)
    assert rgba[CORNER + (3,)].max() == 0 and rgba[CENTRE + (3,)].min() == 255
    np.testing.assert_array_equal(rgba[..., :3], opaque)  # straight alpha: the colour as drawn
    # an exposure change re-tone-maps the kept HDR frame: the alpha goes through that pass too
    view.render(CAM, settings.copy(exposure=1.0), W, H)
    again = view.renderer.read_ldr()
    assert again[CORNER + (3,)].max() == 0 and again[CENTRE + (3,)].min() == 255
    assert again[CENTRE + (0,)].mean() > rgba[CENTRE + (0,)].mean()
    view.render(CAM, RenderSettings(background_opacity=0.5), W, H)
    assert abs(int(view.renderer.read_ldr()[0, 0, 3]) - 128) <= 1


def test_render_cli_background_options(tmp_path, capsys, gl_ctx):
    from relightviewer.cli import main
    from relightviewer.imageio import read_image, write_image

    probe = tmp_path / "sky.exr"
    write_image(probe, _checker_probe())
    png = tmp_path / "cut.png"
    rc = main(["render", "-q", "-o", str(png), "--probe", str(probe), "--size", "48x32", "--exposure", "0",
               "--no-occlusion", "--camera", "30,15", "--background-opacity", "0", "--background-strength", "2"])
    assert rc == 0
    from PIL import Image

    with Image.open(png) as im:
        assert im.mode == "RGBA"
        alpha = np.asarray(im)[..., 3]
    assert alpha[0, 0] == 0 and alpha.max() == 255  # the model is opaque, the sky is cut out
    assert read_image(png).shape[:2] == (32, 48)
    for bad, word in ((["--background-blur", "2"], "--background-blur"), (["--env-strength", "-1"], "--env-strength")):
        assert main(["render", "-q", "-o", str(tmp_path / "x.png"), "--probe", str(probe), *bad]) == 2
        err = capsys.readouterr().err
        assert word in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["render", "-q", "-o", str(tmp_path / "x.jpg"), "--probe", str(probe),
                 "--background-opacity", "0.5"]) == 2
    assert "JPEG has no alpha" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.jpg").exists()
