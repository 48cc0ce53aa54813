"""Procedural textures of the default scene: the hand-made wall texture, the true wall albedo,
an aerial-photo-like ground texture and the roof.

The hand-made wall texture is assembled from tiles, as in the thesis: a siding tile (horizontal
boards) repeated over the facade, a window tile pasted into every window opening, a door tile
into every door, plus sills, floor bands, a plinth and a parapet cap.  The *true albedo* that the
wall-through-a-day renderer uses (:mod:`relightviewer.synth.wallday`) is that texture in linear
units with weathering on top (stains, streaks below the sill ends, board-to-board variation,
fine grain): the reflectance module's output is compared against it.

Every texture is ``(H, W, 3) float32`` linear in [0, 1]; image row 0 is the top of the facade
(or the north edge of the ground), so the OBJ convention ``v = 0`` at the bottom row holds.
Use :func:`srgb_encode` before writing a PNG.  All randomness comes from
``numpy.random.default_rng(seed)``: the same seed gives the same textures.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from relightviewer.errors import InputError
from relightviewer.synth.building import BuildingSpec, FacadeLayout

__all__ = [
    "srgb_encode",
    "srgb_decode",
    "fbm_noise",
    "facade_pixel_grid",
    "siding_tile",
    "window_tile",
    "door_tile",
    "handmade_wall_texture",
    "wall_albedo",
    "ground_texture",
    "roof_texture",
    "site_path_distance",
    "site_trees",
    "FACADE_TREES",
]


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] → sRGB-encoded [0, 1] (IEC 61966-2-1 piecewise curve)."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """sRGB-encoded [0, 1] → linear [0, 1]."""
    x = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def _srgb8(r: int, g: int, b: int) -> np.ndarray:
    return srgb_decode(np.array([r, g, b], dtype=np.float64) / 255.0)


def fbm_noise(shape: tuple[int, int], rng: np.random.Generator, cells: float = 4.0, octaves: int = 4) -> np.ndarray:
    """Fractal value noise ``(H, W) float64`` with zero mean and unit standard deviation.

    Octave ``k`` is a random grid of about ``cells · 2^k`` cells across the larger side,
    upsampled with cubic splines; amplitudes halve per octave.
    """
    h, w = shape
    if h < 1 or w < 1:
        raise InputError(f"noise shape must be positive, got {shape}")
    total = np.zeros((h, w))
    amp = 1.0
    for k in range(octaves):
        n = max(cells * 2**k, 1.0)
        gh = int(np.ceil(n * h / max(h, w))) + 3
        gw = int(np.ceil(n * w / max(h, w))) + 3
        grid = rng.standard_normal((gh, gw))
        rows = (np.arange(h) + 0.5) / h * (gh - 3) + 1.0
        cols = (np.arange(w) + 0.5) / w * (gw - 3) + 1.0
        rr, cc = np.meshgrid(rows, cols, indexing="ij")
        total += amp * ndimage.map_coordinates(grid, [rr, cc], order=3, mode="nearest")
        amp *= 0.5
    total -= total.mean()
    sd = total.std()
    return total / sd if sd > 0 else total


def facade_pixel_grid(layout: FacadeLayout, pixel_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Facade coordinates ``(s, t)`` of the pixel centres, each ``(H, W)``; row 0 is the top."""
    w = int(round(layout.length / pixel_size))
    h = int(round(layout.height / pixel_size))
    if w < 2 or h < 2:
        raise InputError(f"pixel size {pixel_size} m is too coarse for a {layout.length} m facade")
    s = (np.arange(w) + 0.5) * (layout.length / w)
    t = layout.height - (np.arange(h) + 0.5) * (layout.height / h)
    return np.broadcast_to(s[None, :], (h, w)), np.broadcast_to(t[:, None], (h, w))


# ----------------------------------------------------------------------------- tiles
# A tile is a function of tile-local coordinates (a, b) in metres (a right, b up) over its
# rectangle; it returns linear RGB.  Evaluating on coordinates keeps tiles resolution-free.

SIDING = _srgb8(214, 196, 160)
SIDING_GROOVE = _srgb8(168, 150, 118)
BAND = _srgb8(150, 112, 88)
PLINTH = _srgb8(150, 148, 140)
CAP = _srgb8(122, 120, 114)
FRAME = _srgb8(236, 234, 226)
GLASS = _srgb8(46, 60, 72)
GLASS_LIGHT = _srgb8(86, 104, 120)
DOOR = _srgb8(38, 92, 96)
SILL = _srgb8(196, 192, 182)
HANDLE = _srgb8(170, 170, 160)


def siding_tile(a: np.ndarray, b: np.ndarray, board: float = 0.2, groove: float = 0.025) -> np.ndarray:
    """Horizontal siding boards ``board`` m high with a dark groove at each board's lower edge."""
    frac = np.mod(b, board)
    out = np.broadcast_to(SIDING, a.shape + (3,)).copy()
    out[frac < groove] = SIDING_GROOVE
    # Soft shading just above the groove (the board's lap), hand-painted look.
    lap = (frac >= groove) & (frac < 2.5 * groove)
    out[lap] = 0.5 * (SIDING + SIDING_GROOVE) * 0.15 + SIDING * 0.85
    return out


def window_tile(a: np.ndarray, b: np.ndarray, width: float, height: float, frame: float = 0.07) -> np.ndarray:
    """Window: white frame, a central mullion, a transom at 2/3 height, tinted glass."""
    out = np.broadcast_to(GLASS, a.shape + (3,)).copy()
    # A diagonal sky reflection, brighter in the upper left of each pane.
    g = np.clip(1.0 - (a / width + (1.0 - b / height)) * 0.8, 0.0, 1.0)[..., None]
    out = GLASS * (1 - g) + GLASS_LIGHT * g
    is_frame = (a < frame) | (a > width - frame) | (b < frame) | (b > height - frame)
    is_frame |= np.abs(a - width / 2) < frame / 2
    is_frame |= np.abs(b - 2 * height / 3) < frame / 2
    out[is_frame] = FRAME
    return out


def door_tile(a: np.ndarray, b: np.ndarray, width: float, height: float, frame: float = 0.08) -> np.ndarray:
    """Door: frame, a painted leaf with a glass panel in its upper part and a handle."""
    out = np.broadcast_to(DOOR, a.shape + (3,)).copy()
    glass = (a > 0.25 * width) & (a < 0.75 * width) & (b > 0.5 * height) & (b < 0.88 * height)
    out[glass] = GLASS
    handle = (np.abs(a - 0.85 * width) < 0.03) & (np.abs(b - 0.45 * height) < 0.12)
    out[handle] = HANDLE
    is_frame = (a < frame) | (a > width - frame) | (b > height - frame)
    out[is_frame] = FRAME
    return out


def handmade_wall_texture(layout: FacadeLayout, spec: BuildingSpec, pixel_size: float = 0.05) -> np.ndarray:
    """The hand-made facade texture ``(H, W, 3) float32`` (linear), assembled from tiles."""
    s, t = facade_pixel_grid(layout, pixel_size)
    out = siding_tile(s, t)
    # Floor bands at every storey line above the ground floor, plinth, parapet cap.
    for k in range(1, spec.storeys + 1):
        band = np.abs(t - k * spec.storey_height) < 0.1
        out[band] = BAND
    out[t < 0.4] = PLINTH
    out[t > layout.height - 0.15] = CAP
    for s0, s1, t0, t1 in layout.sills(spec):
        m = (s >= s0) & (s < s1) & (t >= t0) & (t < t1)
        out[m] = SILL
    for o in layout.openings:
        m = (s >= o.s0) & (s < o.s1) & (t >= o.t0) & (t < o.t1)
        a, b = s[m] - o.s0, t[m] - o.t0
        w, h = o.s1 - o.s0, o.t1 - o.t0
        out[m] = window_tile(a, b, w, h) if o.kind == "window" else door_tile(a, b, w, h)
    return out.astype(np.float32)


def wall_albedo(
    layout: FacadeLayout, spec: BuildingSpec, pixel_size: float = 0.05, seed: int = 8
) -> np.ndarray:
    """The true diffuse albedo ``(H, W, 3) float32`` of the facade: hand-made texture × weathering.

    Weathering: low-frequency stains (±8 %), dark rain streaks below both ends of every sill
    fading over 1.2 m, board-to-board tint variation (±3 %) and fine grain (±2 %).  Values are
    clipped to [0.02, 0.95].
    """
    rng = np.random.default_rng(seed)
    base = handmade_wall_texture(layout, spec, pixel_size).astype(np.float64)
    s, t = facade_pixel_grid(layout, pixel_size)
    h, w = s.shape
    stains = 1.0 + 0.08 * fbm_noise((h, w), rng, cells=6.0, octaves=4)
    boards = np.floor(t / 0.2).astype(int)
    board_tint = 1.0 + 0.03 * rng.standard_normal(boards.max() + 2)
    grain = 1.0 + 0.02 * rng.standard_normal((h, w))
    streak = np.ones((h, w))
    for s0, s1, t0, _t1 in layout.sills(spec):
        for edge in (s0 + 0.04, s1 - 0.04):
            width = 0.05 + 0.04 * rng.random()
            length = 0.8 + 0.8 * rng.random()
            drop = t0 - spec.sill_thickness - t
            m = (np.abs(s - edge) < width) & (drop > 0) & (drop < length)
            streak[m] *= 1.0 - 0.18 * (1.0 - drop[m] / length)
    is_siding = np.all(np.isclose(base, SIDING, atol=1e-6), axis=-1) | np.all(
        np.isclose(base, SIDING_GROOVE, atol=1e-6), axis=-1
    )
    tint = np.where(is_siding, board_tint[boards], 1.0)
    albedo = base * (stains * grain * streak * tint)[..., None]
    return np.clip(albedo, 0.02, 0.95).astype(np.float32)


# ----------------------------------------------------------------------------- ground / roof


def _segment_distance(px: np.ndarray, pz: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    tt = np.clip(((px - a[0]) * ab[0] + (pz - a[1]) * ab[1]) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.hypot(px - (a[0] + tt * ab[0]), pz - (a[1] + tt * ab[1]))


def _polyline_distance(px, pz, points) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    d = np.full(px.shape, np.inf)
    for a, b in zip(pts[:-1], pts[1:]):
        d = np.minimum(d, _segment_distance(px, pz, a, b))
    return d


def ground_texture(spec: BuildingSpec, size: int = 512, seed: int = 80) -> np.ndarray:
    """Aerial-photo-like ground ``(size, size, 3) float32`` (linear) over ``spec.ground_size`` m.

    Grass with patchy colour, a concrete apron around the building's footprint (drawn as a
    gravel roof), footpaths from the doors to a curved main path, a road with a dashed centre
    line along the north edge, a small car park and trees with their shadows (falling north,
    the sun being in the south).  Row 0 is the north edge (−Z), column 0 the west edge (−X).
    """
    if size < 16:
        raise InputError(f"ground texture size must be at least 16 pixels, got {size}")
    rng = np.random.default_rng(seed)
    g = spec.ground_size
    coords = (np.arange(size) + 0.5) / size * g - g / 2
    x = np.broadcast_to(coords[None, :], (size, size))
    z = np.broadcast_to(coords[:, None], (size, size))  # row 0 → z = −g/2 (north)
    grass_a, grass_b = _srgb8(74, 104, 48), _srgb8(112, 128, 62)
    mix = np.clip(0.5 + 0.3 * fbm_noise((size, size), rng, cells=5, octaves=5), 0.0, 1.0)[..., None]
    out = grass_a * (1 - mix) + grass_b * mix
    out *= (1.0 + 0.06 * rng.standard_normal((size, size)))[..., None]
    concrete = _srgb8(186, 182, 172) * (1.0 + 0.04 * fbm_noise((size, size), rng, cells=20, octaves=2))[..., None]
    asphalt = _srgb8(70, 70, 72) * (1.0 + 0.05 * fbm_noise((size, size), rng, cells=30, octaves=2))[..., None]
    L2, D2 = spec.length / 2, spec.depth / 2
    paths = site_path_distance(x, z, spec)
    path_mask = paths < 1.25
    out[path_mask] = concrete[path_mask]
    # Road along the north edge with a dashed centre line; a car park in the north-east.
    road = z < -g / 2 + 7.0
    out[road] = asphalt[road]
    dash = (np.abs(z - (-g / 2 + 3.5)) < 0.18) & (np.mod(x, 6.0) < 3.0)
    out[dash] = _srgb8(230, 220, 150)
    park = (x > L2 + 16.0) & (x < L2 + 40.0) & (z > -g / 2 + 7.0) & (z < -D2 - 4.0)
    out[park] = asphalt[park]
    stripes = park & (np.mod(x - L2, 2.6) < 0.25) & (np.abs(z - (-D2 - 4.0 - 5.0)) > 0.6)
    out[stripes] = _srgb8(220, 220, 215)
    # Concrete apron around the building and the footprint itself (gravel roof from above).
    apron = (np.abs(x) < L2 + 1.5) & (np.abs(z) < D2 + 1.5)
    out[apron] = concrete[apron]
    footprint = (np.abs(x) < L2) & (np.abs(z) < D2)
    out[footprint] = _srgb8(104, 102, 98)
    # Trees (the same ones that cast shadows on the walls) and their shadows on the ground.
    trees = [(cx, cz, r) for cx, _cy, cz, r in site_trees(spec)]
    for cx, cz, r in trees:
        shadow = np.hypot(x - cx - 0.8, z - cz + 2.5) < r
        out[shadow] *= 0.45
    for cx, cz, r in trees:
        d = np.hypot(x - cx, z - cz)
        canopy = d < r
        leaf = _srgb8(42, 72, 36) * (1.0 + 0.25 * rng.standard_normal((size, size)))[..., None]
        shade = np.clip(1.15 - 0.5 * ((z - cz + r) / (2 * r)), 0.6, 1.15)[..., None]
        out[canopy] = (leaf * shade)[canopy]
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def site_path_distance(x: np.ndarray, z: np.ndarray, spec: BuildingSpec) -> np.ndarray:
    """Distance (m) from ground points ``(x, z)`` to the nearest footpath centre line.

    Footpaths run from the doors of the long facades (south to the main path, north to the
    road) and of the end facades to two north–south connectors; a curved main path crosses the
    south lawn.  Paths are 2.5 m wide.
    """
    g = spec.ground_size
    L2, D2 = spec.length / 2, spec.depth / 2
    x, z = np.asarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64)
    paths = np.full(np.broadcast(x, z).shape, np.inf)
    for b in spec.long_door_bays:
        xc = (b + 0.5) * spec.bay - L2
        paths = np.minimum(paths, _polyline_distance(x, z, [(xc, D2), (xc, D2 + 9.0)]))
        paths = np.minimum(paths, _polyline_distance(x, z, [(-xc, -D2), (-xc, -g / 2 + 7.0)]))
    for b in spec.end_door_bays:
        zc = D2 - (b + 0.5) * spec.bay  # east facade: s runs towards −z
        paths = np.minimum(paths, _polyline_distance(x, z, [(L2, zc), (L2 + 10.0, zc)]))
        paths = np.minimum(paths, _polyline_distance(x, z, [(-L2, -zc), (-L2 - 10.0, -zc)]))
    u = np.linspace(0.0, 1.0, 24)
    curve = np.stack([-g / 2 + u * g, D2 + 9.0 + 6.0 * np.sin(np.pi * u * 1.3) - 3.0 * u], axis=-1)
    paths = np.minimum(paths, _polyline_distance(x, z, curve))
    paths = np.minimum(paths, _polyline_distance(x, z, [(L2 + 10.0, D2 + 8.0), (L2 + 10.0, -g / 2 + 9.0)]))
    paths = np.minimum(paths, _polyline_distance(x, z, [(-L2 - 10.0, D2 + 10.0), (-L2 - 10.0, -g / 2 + 9.0)]))
    return paths


#: Trees planted near the facades (x, canopy-centre height, z, canopy radius; metres), so that
#: the walls get moving cast shadows through the day as real walls do.
FACADE_TREES = ((-12.0, 6.5, 12.8, 3.0), (7.5, 6.0, 12.5, 2.8), (14.5, 7.0, 13.5, 3.2), (25.5, 6.0, -4.8, 2.2))


def site_trees(spec: BuildingSpec, count: int = 16, seed: int = 81) -> np.ndarray:
    """Trees of the site, ``(N, 4) float64``: ``x, canopy-centre height, z, canopy radius`` (m).

    :data:`FACADE_TREES` plus ``count`` more, rejection-sampled on the lawns (away from the
    building, the paths, the road, the car park and each other) with canopy radii 2–3.8 m
    and canopy centres 1.8–2.4 radii above the ground.  The ground texture draws them and
    :mod:`relightviewer.synth.wallday` casts their shadows on the walls.
    """
    rng = np.random.default_rng(seed)
    g = spec.ground_size
    L2, D2 = spec.length / 2, spec.depth / 2
    trees = [tuple(t) for t in FACADE_TREES]
    for _ in range(50 * count):
        if len(trees) >= count + len(FACADE_TREES):
            break
        cx, cz = rng.uniform(-g / 2 + 5, g / 2 - 5, size=2)
        r = rng.uniform(2.0, 3.8)
        height = r * rng.uniform(1.8, 2.4)
        if abs(cx) < L2 + 4 + r and abs(cz) < D2 + 4 + r:
            continue
        if cz < -g / 2 + 9 + r or (abs(cx - (L2 + 28)) < 14 + r and cz < -D2 - 2):
            continue
        if float(site_path_distance(cx, cz, spec)) < 2.0 + r:
            continue
        if any(np.hypot(cx - a, cz - b) < r + rr for a, _h, b, rr in trees):
            continue
        trees.append((cx, height, cz, r))
    return np.asarray(trees, dtype=np.float64)


def roof_texture(spec: BuildingSpec, pixel_size: float = 0.1, seed: int = 12) -> np.ndarray:
    """Flat-roof texture ``(H, W, 3) float32`` (linear): grey membrane, parapet cap, vents, units.

    Row 0 is the north edge, column 0 the west edge (the roof mesh's uv = (east, north))."""
    rng = np.random.default_rng(seed)
    w = int(round(spec.length / pixel_size))
    h = int(round(spec.depth / pixel_size))
    x = (np.arange(w)[None, :] + 0.5) * pixel_size
    z = (np.arange(h)[:, None] + 0.5) * pixel_size
    x, z = np.broadcast_arrays(x, z)
    membrane = _srgb8(118, 116, 112) * (1.0 + 0.06 * fbm_noise((h, w), rng, cells=12, octaves=4))[..., None]
    out = membrane * (1.0 + 0.04 * rng.standard_normal((h, w)))[..., None]
    edge = (x < 0.3) | (x > spec.length - 0.3) | (z < 0.3) | (z > spec.depth - 0.3)
    out[edge] = CAP
    for cx in np.arange(spec.bay, spec.length, 2 * spec.bay):
        vent = np.hypot(x - cx, z - spec.depth / 2) < 0.25
        out[vent] = _srgb8(60, 60, 62)
    for cx in (spec.length * 0.3, spec.length * 0.7):
        unit = (np.abs(x - cx) < 1.2) & (np.abs(z - spec.depth / 2 + 1.5) < 0.8)
        out[unit] = _srgb8(170, 172, 170)
        fan = np.hypot(x - cx, z - spec.depth / 2 + 1.5) < 0.5
        out[fan] = _srgb8(50, 52, 55)
    return np.clip(out, 0.0, 1.0).astype(np.float32)
