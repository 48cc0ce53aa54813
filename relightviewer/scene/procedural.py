"""A small procedural scene built in memory: the fallback when assets/default_scene/ is missing.

A box building (16 m × 7 m × 10 m) whose four walls share the texture set ``"wall"`` (a brick
reflectance map, a hand-made-looking texture and a radiance map = reflectance × a baked
illumination), glass windows, a flat roof and a ground plane, lit by procedural sky probes with
a one-pixel sun brighter than float16's 65504.  ``relightviewer assets build`` writes the real
default scene; this exists so the viewer and ``relightviewer render`` work before that ran.
"""

from __future__ import annotations

import numpy as np

from relightviewer.probe.layouts import latlong_directions, latlong_solid_angles
from relightviewer.scene.model import Material, Part, ProbeSource, Scene, TextureSet

__all__ = ["procedural_scene", "procedural_sky", "quad", "brick_maps"]

BUILDING = (16.0, 7.0, 10.0)  # width (x), height (y), depth (z), metres


def quad(name: str, origin, edge_u, edge_v, material: Material, *, uv_scale=(1.0, 1.0), **kw) -> Part:
    """A rectangle ``origin + s·edge_u + t·edge_v`` (s, t ∈ [0, 1]) facing ``edge_u × edge_v``."""
    o, eu, ev = (np.asarray(a, dtype=np.float64) for a in (origin, edge_u, edge_v))
    pos = np.array([o, o + eu, o + eu + ev, o + ev])
    n = np.cross(eu, ev)
    n /= np.linalg.norm(n)
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]) * np.asarray(uv_scale)
    return Part(name, pos, np.tile(n, (4, 1)), uv, np.array([[0, 1, 2], [0, 2, 3]]), material, **kw)


def ground_disc(scene: Scene, *, albedo: float = 0.5, radius_factor: float = 2.5, segments: int = 96) -> Part:
    """A horizontal disc under an imported model (a shadow catcher lit by the same light).

    Centred below the middle of the model's bounds at its lowest point, radius
    ``radius_factor`` × the half-diagonal of its footprint, grey ``albedo`` (linear), named
    ``"ground"`` and not framed by the camera.  Rings of vertices (a fan split into ``segments``
    sectors and 8 rings) so that per-vertex occlusion near the model has vertices to live on.
    """
    lo, hi = scene.bounds()
    centre = (lo + hi) / 2.0
    radius = radius_factor * 0.5 * float(np.hypot(hi[0] - lo[0], hi[2] - lo[2])) or 1.0
    rings = 8
    r = radius * (np.arange(1, rings + 1) / rings) ** 1.5  # denser near the model
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring_xz = r[:, None, None] * np.stack([np.cos(phi), -np.sin(phi)], axis=-1)[None]  # (rings, seg, 2)
    xz = np.concatenate([[[0.0, 0.0]], ring_xz.reshape(-1, 2)])
    pos = np.stack([xz[:, 0] + centre[0], np.full(len(xz), lo[1]), xz[:, 1] + centre[2]], axis=1)
    seg = np.arange(segments)
    nxt = (seg + 1) % segments
    tris = [np.stack([np.zeros(segments, int), 1 + seg, 1 + nxt], axis=1)]
    for k in range(rings - 1):
        a, b = 1 + k * segments, 1 + (k + 1) * segments
        tris.append(np.stack([a + seg, b + seg, b + nxt], axis=1))
        tris.append(np.stack([a + seg, b + nxt, a + nxt], axis=1))
    idx = np.concatenate(tris)
    uv = (xz / (2.0 * radius)) + 0.5
    mat = Material("ground", "diffuse", albedo=(albedo, albedo, albedo))
    return Part("ground", pos, np.tile([0.0, 1.0, 0.0], (len(pos), 1)), uv, idx, mat, focus=False)


def _merge(name: str, parts: list[Part], **kw) -> Part:
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    return Part(
        name,
        np.concatenate([p.positions for p in parts]),
        np.concatenate([p.normals for p in parts]),
        np.concatenate([p.uvs for p in parts]),
        np.concatenate([p.indices + o for p, o in zip(parts, offsets, strict=True)]),
        parts[0].material,
        **kw,
    )


def brick_maps(size: int = 256, seed: int = 7) -> TextureSet:
    """Wall texture set ``(size, size, 3) float32`` each: reflectance, texture, radiance."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] + 0.5
    rows = 16
    bh = size / rows
    row = (y // bh).astype(int)
    bw = 2 * bh
    shift = (row % 2) * bw / 2
    col = ((x + shift) // bw).astype(int)
    mortar = ((y % bh) < 1.5) | (((x + shift) % bw) < 1.5)
    tint = rng.uniform(0.75, 1.15, size=(rows, int(size / bw) + 2))[row, col]
    brick = np.array([0.42, 0.17, 0.11]) * tint[..., None]
    grain = 1.0 + 0.08 * rng.standard_normal((size, size))[..., None]
    refl = np.where(mortar[..., None], np.array([0.55, 0.54, 0.5]), brick * grain)
    refl = np.clip(refl, 0.0, 1.0)
    # "hand-made": flatter, more saturated bricks, crisp mortar, no grain
    texture = np.where(mortar[..., None], np.array([0.7, 0.7, 0.66]), np.array([0.5, 0.12, 0.06]) * tint[..., None])
    # captured radiance = reflectance x an illumination baked in at capture time (sun from the
    # upper left, darker near the ground), in relative radiance units
    u, v = x / size, 1.0 - y / size
    illum = 800.0 * (0.35 + 0.65 * np.clip(0.6 + 0.6 * v - 0.4 * u, 0.0, 1.0))
    radiance = refl * illum[..., None]
    return TextureSet(
        radiance=radiance.astype(np.float32),
        reflectance=refl.astype(np.float32),
        texture=np.clip(texture, 0.0, 1.0).astype(np.float32),
    )


def procedural_sky(
    height: int = 256,
    sun_elevation: float = 50.0,
    sun_azimuth: float = 135.0,
    sun_irradiance: float = 3.0 * np.pi,
    overcast: float = 0.0,
    sky_color=(0.35, 0.55, 1.0),
) -> np.ndarray:
    """A lat-long sky ``(height, 2·height, 3) float32``: a horizon-to-zenith gradient, a darker
    ground and a one-pixel sun giving ``sun_irradiance`` at normal incidence.

    ``sun_azimuth`` is measured from −Z toward +X (lat-long φ); ``overcast`` in [0, 1] greys the sky
    and dims the sun to nothing at 1.
    """
    d = latlong_directions(height)
    y = d[..., 1]
    sky = np.asarray(sky_color)
    horizon = np.array([1.0, 1.0, 1.0])
    t = np.clip(y, 0.0, 1.0)[..., None] ** 0.5
    upper = horizon * (1 - t) + sky * t
    grey = np.array([0.8, 0.8, 0.8])
    upper = upper * (1 - overcast) + grey * overcast
    ground = np.array([0.18, 0.16, 0.13]) * (1.0 + 0.5 * np.clip(1.0 + y, 0, 1))[..., None]
    img = np.where((y >= 0)[..., None], upper, ground) * (1.0 + 0.5 * overcast)
    if overcast < 1.0:
        el, az = np.radians(sun_elevation), np.radians(sun_azimuth)
        theta = np.pi / 2 - el
        row = min(int(theta / np.pi * height), height - 1)
        col = min(int((az / (2 * np.pi) + 0.5) % 1.0 * 2 * height), 2 * height - 1)
        omega = latlong_solid_angles(height)[row, col]
        img[row, col] += np.array([1.0, 0.95, 0.85]) * sun_irradiance * (1.0 - overcast) / omega
    return img.astype(np.float32)


def procedural_scene() -> Scene:
    """The in-memory fallback scene (see the module docstring); ``scene.procedural`` is True."""
    w, h, d = BUILDING
    x0, x1, z0, z1 = -w / 2, w / 2, -d / 2, d / 2
    painted = Material("painted", "diffuse", albedo=(1.0, 1.0, 1.0))
    roof_mat = Material("roof", "diffuse", albedo=(0.3, 0.3, 0.32))
    ground_mat = Material("ground", "diffuse", albedo=(0.35, 0.33, 0.3))
    glass = Material("glass", "glass", ior=1.5, tint=(0.6, 0.7, 0.7))
    walls = _merge(
        "walls",
        [
            quad("front", (x0, 0, z1), (w, 0, 0), (0, h, 0), painted),
            quad("right", (x1, 0, z1), (0, 0, -d), (0, h, 0), painted),
            quad("back", (x1, 0, z0), (-w, 0, 0), (0, h, 0), painted),
            quad("left", (x0, 0, z0), (0, 0, d), (0, h, 0), painted),
        ],
        texture_set="wall",
    )
    eps = 0.02
    windows = []
    for i in range(4):
        cx = x0 + (i + 0.5) * w / 4
        for level in (1.2, 4.4):
            windows.append(quad("wf", (cx - 1.0, level, z1 + eps), (2.0, 0, 0), (0, 1.6, 0), glass))
            windows.append(quad("wb", (cx + 1.0, level, z0 - eps), (-2.0, 0, 0), (0, 1.6, 0), glass))
    for i in range(2):
        cz = z1 - (i + 0.5) * d / 2
        for level in (1.2, 4.4):
            windows.append(quad("wr", (x1 + eps, level, cz + 1.0), (0, 0, -2.0), (0, 1.6, 0), glass))
            windows.append(quad("wl", (x0 - eps, level, cz - 1.0), (0, 0, 2.0), (0, 1.6, 0), glass))
    roof = quad("roof", (x0, h, z1), (w, 0, 0), (0, 0, -d), roof_mat)
    g = 60.0
    rng = np.random.default_rng(3)
    ground_tex = (0.8 + 0.2 * rng.random((64, 64, 1)) * np.ones(3)).astype(np.float32)
    ground = quad(
        "ground", (-g, 0, g), (2 * g, 0, 0), (0, 0, -2 * g), ground_mat,
        uv_scale=(20, 20), texture=ground_tex, focus=False,
    )
    probes = [
        ProbeSource("noon", image=procedural_sky(sun_elevation=60.0, sun_azimuth=150.0), time=12.0),
        ProbeSource(
            "afternoon",
            image=procedural_sky(sun_elevation=25.0, sun_azimuth=240.0, sky_color=(0.5, 0.6, 0.9)),
            time=16.0,
        ),
        ProbeSource("overcast", image=procedural_sky(overcast=1.0)),
    ]
    return Scene(
        name="procedural building (fallback)",
        parts=[walls, _merge("windows", windows), roof, ground],
        texture_sets={"wall": brick_maps()},
        probes=probes,
        default_probe="noon",
        procedural=True,
    )
