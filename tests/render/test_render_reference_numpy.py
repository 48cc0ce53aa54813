"""The renderer's linear frame against a numpy reference: a diffuse sphere under real probes.

A convex sphere sees no part of itself, so a pixel whose normal is n shows exactly
``albedo · E(n) / π`` with ``E(n) = Σ_pixels L · max(0, n·ω) · Δω`` over the probe's lat-long
pixels (shared/DESIGN.md directions, exact band solid angles).  The normals come from intersecting
each pixel-centre ray with the unit sphere (OrbitCamera.pixel_directions), independent of the
renderer.  The probes are box-downsampled to 256×128 (power kept exactly) so the test is fast;
renderer and reference get the same array.  The first test checks the quadrature on probes with a
known answer.

Thresholds are the goals of issue 12 for the sphere (median ≤ 2 %, p90 ≤ 5 % per-pixel relative
error, RGB summed), with the renderer's default settings (``SceneView(ctx)``, ``RenderSettings()``)
— the same figures benchmarks/bench_reference.py measures against Mitsuba 3.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gl

PROBES = Path(__file__).resolve().parents[3] / "shared" / "data" / "probes"
ALBEDO = 0.5
MEDIAN_GOAL, P90_GOAL = 0.02, 0.05
SIZE = 64


def _latlong(h: int, w: int):
    """Pixel-centre directions ``(H, W, 3)`` and exact solid angles ``(H, W)`` (DESIGN.md)."""
    theta = np.pi * (np.arange(h) + 0.5) / h
    phi = 2.0 * np.pi * ((np.arange(w) + 0.5) / w - 0.5)
    st, ct, sp, cp = np.sin(theta)[:, None], np.cos(theta)[:, None], np.sin(phi)[None, :], np.cos(phi)[None, :]
    d = np.stack(np.broadcast_arrays(st * sp, ct, -st * cp), axis=-1)
    edges = np.cos(np.pi * np.arange(h + 1) / h)
    omega = np.broadcast_to(((edges[:-1] - edges[1:]) * 2.0 * np.pi / w)[:, None], (h, w))
    return d, omega


def _lights(latlong: np.ndarray):
    """``(directions (M, 3), power (M, 3))``: every pixel as a light of power ``L·Δω``."""
    d, omega = _latlong(*latlong.shape[:2])
    return d.reshape(-1, 3), (latlong.astype(np.float64) * omega[..., None]).reshape(-1, 3)


def _irradiance(dirs: np.ndarray, power: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``E(n) = Σ max(0, n·ω) P``, ``(N, 3)``: float32 products in cache-sized chunks of normals
    (the sums of ~32k terms stay within 1e-6 of float64's), accumulated in float64."""
    out = np.empty((len(normals), 3))
    d32, p32 = np.ascontiguousarray(dirs.T, np.float32), power.astype(np.float32)
    n32 = normals.astype(np.float32)
    for i in range(0, len(normals), 64):
        cos = n32[i:i + 64] @ d32
        np.maximum(cos, 0.0, out=cos)
        out[i:i + 64] = cos @ p32
    return out


def _read_small(path: Path, factor: int = 4) -> np.ndarray:
    """The probe box-downsampled by ``factor`` with solid-angle weights (power kept exactly): a
    256×128 probe keeps the test fast (the renderer's probe preparation scales with the pixels);
    renderer and reference get the same array.  bench_reference.py runs the full 1k probes."""
    from relightviewer.imageio import read_image

    src = read_image(path).astype(np.float64)
    h, w = src.shape[0] // factor, src.shape[1] // factor
    _, omega = _latlong(*src.shape[:2])
    sums = (src * omega[..., None]).reshape(h, factor, w, factor, 3).sum(axis=(1, 3))
    return (sums / omega.reshape(h, factor, w, factor).sum(axis=(1, 3))[..., None]).astype(np.float32)


def _probe(name: str) -> Path:
    path = PROBES / f"{name}_1k.hdr"
    if not path.is_file():
        pytest.skip(f"{path}: shared test data not available")
    return path


def test_the_reference_itself():
    """The quadrature: white furnace (E = π for every normal) and a linear probe L = 1 + a·ω,
    whose irradiance is exactly E(n) = π + (2π/3) a·n."""
    rng = np.random.default_rng(5)
    normals = rng.normal(size=(64, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    np.testing.assert_allclose(_irradiance(*_lights(np.ones((128, 256, 3))), normals), np.pi, rtol=2e-4)
    a = np.array([0.3, -0.5, 0.4])
    d, _ = _latlong(128, 256)
    linear = np.repeat((1.0 + d @ a)[..., None], 3, axis=-1)
    expected = np.pi + 2.0 * np.pi / 3.0 * (normals @ a)
    np.testing.assert_allclose(_irradiance(*_lights(linear), normals)[:, 0], expected, rtol=5e-4)


def _sphere_scene():
    import trimesh

    from relightviewer.scene import Material, Part, Scene

    m = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    v = np.asarray(m.vertices, np.float64)
    mat = Material("grey", "diffuse", albedo=(ALBEDO,) * 3)
    return Scene("sphere", [Part("sphere", v, v / np.linalg.norm(v, axis=1, keepdims=True),
                                 np.zeros((len(v), 2)), np.asarray(m.faces), mat)])


def _sphere_normals(cam, size: int):
    """Normals of the unit sphere at the pixel centres ``(H, W, 3)`` and where the ray hits it."""
    d = cam.pixel_directions(size, size)
    o = cam.eye()
    b = d @ o
    disc = b * b - (o @ o - 1.0)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return o + t[..., None] * d, disc > 0


# Measured 2026-12-21 with the renderer's default settings, sphere 64², probes at 256×128, mask
# eroded 2 px, median / p90 — 16² irradiance cube (8692ab1): forest_slope 0.4 % / 1.0 %,
# rooitou_park 0.3 % / 0.6 %, studio_small_03 0.2 % / 7.0 %; 32² cube: 0.05 % / 0.14 %, 0.03 % / 0.29 %,
# 0.15 % / 1.6 % (the full 1k probe against Mitsuba: see benchmarks/reference.md).
CASES = [
    pytest.param("forest_slope", id="forest_slope"),  # overcast, max 59: the smooth case
    pytest.param("rooitou_park", id="rooitou_park"),  # a 65k sun: split off, lit as a directional light
    # p90 7.0 % with the 16² irradiance cube of 8692ab1 (the dim band past the main softbox's
    # terminator); 1.6 % (median 0.15 %) with the 32² cube
    pytest.param("studio_small_03", id="studio_small_03"),
]


@pytest.mark.parametrize("probe", CASES)
def test_sphere_matches_exact_irradiance(gl_ctx, probe):
    from scipy.ndimage import binary_erosion

    from relightviewer.render import OrbitCamera, RenderSettings
    from relightviewer.render.view import SceneView

    latlong = _read_small(_probe(probe))
    cam = OrbitCamera(azimuth=30.0, elevation=15.0, distance=1.05 / np.sin(np.radians(25.0)),
                      target=(0.0, 0.0, 0.0), fov_y=50.0)
    view = SceneView(gl_ctx)  # the default lighting session, as `relightviewer render` makes it
    try:
        view.set_scene(_sphere_scene())
        view.lighting.set_probe(probe, latlong)
        view.render(cam, RenderSettings(show_background=False, background_color=(-1.0, -1.0, -1.0)), SIZE, SIZE)
        hdr = view.read_hdr().astype(np.float64)
    finally:
        view.release()
    normals, hit = _sphere_normals(cam, SIZE)
    covered = ~np.all(hdr == -1.0, axis=-1)
    mask = binary_erosion(covered & hit, np.ones((3, 3), bool), iterations=2)
    assert mask.sum() > 0.4 * SIZE * SIZE  # the sphere fills the frame
    expected = ALBEDO / np.pi * _irradiance(*_lights(latlong), normals[mask])
    err = np.abs(hdr[mask] - expected).sum(axis=1) / expected.sum(axis=1)
    median, p90 = float(np.median(err)), float(np.percentile(err, 90))
    assert median <= MEDIAN_GOAL and p90 <= P90_GOAL, f"{probe}: median {median:.2%}, p90 {p90:.2%}"
