"""Synthetic ground truth for reflectance estimation: a wall through a day.

A procedural facade albedo (clapboard siding, windows with trim and mullions, a door, a
foundation band) is lit by a sky term plus a sun whose direction follows a day's arc; occluders
in front of the wall (a roof eave, a lamp post, a tree canopy with gaps) cast *moving* soft
shadows, and the sun's strength and colour change with its elevation and with passing clouds (a
global intensity change).  ``images = albedo × illumination`` exactly, so a reflectance
estimator can be scored against ``albedo`` (up to scale).  Optional violations of the model
test robustness: passers-by (``transients``), windows opened in a few frames
(``open_windows``), sensor noise and 8-bit quantisation/clipping.

Geometry (wall frame): x to the right, y up, z out of the wall towards the viewer; image rows
grow downwards.  An occluder is a planar silhouette parallel to the wall at depth ``z`` pixels;
a wall point ``p`` is shadowed when ``p + (z / s_z) · s`` (``s`` the unit sun direction) lies in
the silhouette, which is exact for such occluders.  The penumbra width is the sun's angular
diameter (0.53°) times the depth.

Public API
----------
``siding_albedo(height, width, seed=0, ...)`` → ``(H, W, 3) float32`` albedo;
``sun_path(n_images, ...)`` → ``(N, 3)`` sun directions;
``day_illumination(height, width, n_images, seed=0, ...)`` → ``(N, H, W, 3) float32``;
``synthetic_wall(height=192, width=256, n_images=26, seed=0, ...)`` → :class:`WallSequence`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["WallSequence", "siding_albedo", "sun_path", "day_illumination", "synthetic_wall"]

_SUN_DIAMETER = np.deg2rad(0.53)


@dataclass(frozen=True)
class WallSequence:
    """A synthetic photo sequence of one wall with its ground truth.

    Attributes
    ----------
    images : (N, H, W, 3) float32
        The "photos": ``albedo × illumination`` with any transients, noise and quantisation.
    albedo : (H, W, 3) float32
        Ground-truth reflectance in (0, 1) (without transients or opened windows).
    illumination : (N, H, W, 3) float32
        Ground-truth illumination (sky + sun × visibility × cos incidence).
    sun_directions : (N, 3) float64
        Unit sun directions in the wall frame (x right, y up, z out of the wall).
    transient_masks : (N, H, W) bool
        Pixels where ``images`` deliberately violate ``albedo × illumination`` (passers-by,
        opened windows).
    window_boxes : list of (row0, row1, col0, col1)
        The glass rectangles of the facade.
    """

    images: np.ndarray
    albedo: np.ndarray
    illumination: np.ndarray
    sun_directions: np.ndarray
    transient_masks: np.ndarray
    window_boxes: list


def _window_layout(height: int, width: int, rows: int, cols: int):
    """Glass rectangles (r0, r1, c0, c1) on a regular grid above the foundation band."""
    boxes = []
    usable_h = int(height * 0.82)
    top = int(height * 0.14)
    cell_h = max(1, (usable_h - top) // max(rows, 1))
    cell_w = max(1, width // max(cols, 1))
    for i in range(rows):
        for j in range(cols):
            r0 = top + i * cell_h + cell_h // 5
            r1 = top + (i + 1) * cell_h - cell_h // 5
            c0 = j * cell_w + cell_w // 4
            c1 = (j + 1) * cell_w - cell_w // 4
            if r1 - r0 >= 3 and c1 - c0 >= 3:
                boxes.append((r0, r1, c0, c1))
    return boxes


def siding_albedo(
    height: int,
    width: int,
    seed: int = 0,
    *,
    board_height: float | None = None,
    paint=(0.72, 0.66, 0.52),
    window_grid: tuple[int, int] = (2, 4),
    return_windows: bool = False,
):
    """A procedural facade albedo: painted clapboard siding with windows, trim and a foundation.

    Parameters
    ----------
    height, width : int
        Size in pixels.
    seed : int
        Seed for the paint variation and wood grain.
    board_height : float, optional
        Clapboard height in pixels (default ``max(4, height / 24)``).
    paint : (3,) floats
        Siding paint colour (linear albedo).
    window_grid : (rows, cols)
        Windows on a regular grid; ``(0, 0)`` for none.
    return_windows : bool
        Also return the glass rectangles.

    Returns
    -------
    albedo : (H, W, 3) float32 in [0.03, 0.95]
    windows : list of (row0, row1, col0, col1), only with ``return_windows``
    """
    rng = np.random.default_rng(seed)
    bh = float(board_height) if board_height else max(4.0, height / 24.0)
    y = np.arange(height, dtype=np.float64)[:, None] + 0.5
    x = np.arange(width, dtype=np.float64)[None, :] + 0.5
    paint = np.asarray(paint, np.float64)
    # Clapboards: a slightly darker lap line at the bottom of each board, a gentle ramp within it,
    # and per-board paint variation plus a fine horizontal grain.
    board = np.floor(y / bh)
    frac = y / bh - board
    n_boards = int(board.max()) + 2
    board_tone = 1.0 + 0.05 * rng.standard_normal(n_boards)
    tone = board_tone[board.astype(int)] * (0.93 + 0.07 * frac) * np.where(frac > 0.88, 0.62, 1.0)
    grain_f = rng.uniform(0.15, 0.4, size=3)
    grain_p = rng.uniform(0, 2 * np.pi, size=3)
    grain = 1.0 + 0.025 * sum(
        np.sin(f * x + 3.0 * np.sin(0.05 * x + p) + 7.0 * board) for f, p in zip(grain_f, grain_p)
    )
    alb = paint[None, None, :] * (tone * grain)[..., None]
    # Foundation band (concrete, mottled).
    base = int(height * 0.88)
    mottle = 1.0 + 0.08 * rng.standard_normal((height - base, width))
    alb[base:] = np.array([0.42, 0.41, 0.40]) * mottle[..., None]
    # Corner boards (white trim) at both ends.
    trim = np.array([0.85, 0.85, 0.82])
    cb = max(1, width // 40)
    alb[:base, :cb] = trim
    alb[:base, width - cb :] = trim
    # Windows: white trim, dark glass with a soft sky-reflection gradient, mullions.
    boxes = _window_layout(height, width, *window_grid) if window_grid[0] and window_grid[1] else []
    for r0, r1, c0, c1 in boxes:
        t = max(1, (r1 - r0) // 8)
        alb[max(r0 - t, 0) : r1 + t, max(c0 - t, 0) : c1 + t] = trim
        gy = np.linspace(0.0, 1.0, r1 - r0)[:, None, None]
        glass = np.array([0.08, 0.10, 0.13]) * (1.3 - 0.6 * gy) * np.ones((1, c1 - c0, 1))
        alb[r0:r1, c0:c1] = glass
        mr = (r0 + r1) // 2
        mc = (c0 + c1) // 2
        mw = max(1, t // 2)
        alb[mr - mw : mr + mw, c0:c1] = trim
        alb[r0:r1, mc - mw : mc + mw] = trim
        # sill: a darker painted band under the trim
        alb[min(r1 + t, height - 1) : min(r1 + 2 * t, height), max(c0 - 2 * t, 0) : c1 + 2 * t] = [0.55, 0.52, 0.45]
    alb = np.clip(alb, 0.03, 0.95).astype(np.float32)
    return (alb, boxes) if return_windows else alb


def sun_path(n_images: int, *, max_elevation_deg: float = 62.0, azimuth_range_deg: float = 75.0) -> np.ndarray:
    """Sun directions across a day for a wall facing the sun at noon.

    Azimuth (about the wall normal) sweeps ``−range … +range`` and the elevation follows a
    sine arc from 8° to ``max_elevation_deg``.  Returns ``(N, 3)`` unit vectors (x right, y up,
    z out of the wall), all with ``z > 0`` (the sun in front of the wall).
    """
    if n_images < 1:
        raise ValueError("n_images must be at least 1")
    s = np.linspace(0.0, 1.0, n_images) if n_images > 1 else np.array([0.5])
    az = np.deg2rad(azimuth_range_deg) * (2.0 * s - 1.0)
    el = np.deg2rad(8.0 + (max_elevation_deg - 8.0) * np.sin(np.pi * s))
    d = np.stack([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)], axis=1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _soft(sdf: np.ndarray, width: float) -> np.ndarray:
    """Coverage in [0, 1] from a signed distance (negative inside) with a linear edge of ``width``."""
    return np.clip(0.5 - sdf / max(width, 1e-6), 0.0, 1.0)


def _occluders(height: int, width: int, rng: np.random.Generator):
    """Occluders as (depth, sdf(x, y)) pairs; x, y in pixels, y down (image rows)."""
    occ = []
    eave_row = -0.02 * height  # roof edge just above the image
    z_eave = 0.25 * height

    def eave(x, y):
        return y - eave_row  # inside (negative) above the roof line

    occ.append((z_eave, eave))
    # Lamp post: a vertical bar standing on the ground in front of the wall.
    px = rng.uniform(0.55, 0.7) * width
    pw = max(2.0, width / 90.0)
    top = -0.5 * height
    z_post = 0.35 * height

    def post(x, y, px=px, pw=pw, top=top):
        return np.maximum(np.abs(x - px) - pw / 2, top - y)

    occ.append((z_post, post))
    # Tree canopy: clumps of leaves (disks) with gaps, plus a trunk.
    cx = rng.uniform(0.1, 0.3) * width
    cy = -0.1 * height
    clumps = [
        (cx + rng.normal(0, 0.09 * width), cy + rng.normal(0, 0.08 * height), rng.uniform(0.04, 0.09) * width)
        for _ in range(22)
    ]
    gaps = [
        (cx + rng.normal(0, 0.08 * width), cy + rng.normal(0, 0.07 * height), rng.uniform(0.006, 0.015) * width)
        for _ in range(30)
    ]
    trunk_w = max(3.0, width / 45.0)
    z_tree = 0.5 * height

    def tree(x, y, clumps=clumps, gaps=gaps, cx=cx, cy=cy, trunk_w=trunk_w):
        d = np.maximum(np.abs(x - cx) - trunk_w / 2, cy - y)
        for ax, ay, r in clumps:
            d = np.minimum(d, np.hypot(x - ax, y - ay) - r)
        for gx, gy, r in gaps:
            d = np.maximum(d, r - np.hypot(x - gx, y - gy))
        return d

    occ.append((z_tree, tree))
    return occ


def day_illumination(
    height: int,
    width: int,
    n_images: int,
    seed: int = 0,
    *,
    sun_directions: np.ndarray | None = None,
    sun_strength: float = 4.0,
    sky=(0.55, 0.62, 0.80),
    clouds: float = 0.25,
) -> np.ndarray:
    """Illumination images of a wall through a day: sky + sun × cos × moving soft shadows.

    Parameters
    ----------
    height, width, n_images : int
    seed : int
        Occluder placement and cloud cover.
    sun_directions : (N, 3) array, optional
        Default :func:`sun_path`.
    sun_strength : float
        Direct sun irradiance at normal incidence relative to the sky term.
    sky : (3,) floats
        Sky (ambient) irradiance colour; it also dims and brightens over the day.
    clouds : float
        Fraction of images in which a cloud dims the sun (to 5–60 %): a global intensity change.

    Returns
    -------
    (N, H, W, 3) float32, positive
    """
    rng = np.random.default_rng(seed + 7919)
    sun = sun_path(n_images) if sun_directions is None else np.asarray(sun_directions, np.float64)
    occ = _occluders(height, width, rng)
    y = np.arange(height, dtype=np.float64)[:, None] + 0.5
    x = np.arange(width, dtype=np.float64)[None, :] + 0.5
    sky = np.asarray(sky, np.float64)
    out = np.empty((len(sun), height, width, 3), np.float32)
    for t, s in enumerate(sun):
        sz = max(float(s[2]), 1e-3)
        vis = np.ones((height, width), np.float64)
        for z, sdf in occ:
            # Image rows grow downwards, the sun's y grows upwards.
            xs = x + z * s[0] / sz
            ys = y - z * s[1] / sz
            vis *= 1.0 - _soft(sdf(xs, ys), z * _SUN_DIAMETER / sz + 0.5)
        el = np.arcsin(np.clip(s[1], -1, 1))
        strength = sun_strength * np.sin(max(el, 0.02)) ** 0.3
        if rng.random() < clouds:
            strength *= rng.uniform(0.05, 0.6)
        warm = np.array([1.0, 0.93 - 0.25 * np.exp(-el / 0.25), 0.85 - 0.45 * np.exp(-el / 0.25)])
        sky_t = sky * (0.6 + 0.4 * np.sin(max(el, 0.0)))
        out[t] = sky_t + (strength * sz) * warm * vis[..., None]
    return out


def synthetic_wall(
    height: int = 192,
    width: int = 256,
    n_images: int = 26,
    seed: int = 0,
    *,
    transients: int = 0,
    open_windows: int = 0,
    noise: float = 0.0,
    quantize_bits: int | None = None,
    exposure: float | None = None,
    window_grid: tuple[int, int] = (2, 4),
    clouds: float = 0.25,
) -> WallSequence:
    """A wall photographed ``n_images`` times through a day, with its ground truth.

    Parameters
    ----------
    height, width, n_images : int
    seed : int
        Everything random derives from it (reproducible).
    transients : int
        Number of images with a passer-by (a dark or bright figure, fully unlike the wall).
    open_windows : int
        Number of images in which one window is open (its glass replaced by a dark interior).
    noise : float
        Relative Gaussian noise (e.g. 0.01 for 1 %) added to the images.
    quantize_bits : int, optional
        Quantise to this many bits after scaling by ``exposure`` (clipping highlights to 1) — an
        LDR sequence with saturated pixels, values in [0, 1].
    exposure : float, optional
        Multiplier of the images (not of ``illumination``), applied before quantisation; with
        ``quantize_bits`` the default maps the median image value to 0.35, without it 1.
    window_grid : (rows, cols)
    clouds : float
        See :func:`day_illumination`.

    Returns
    -------
    WallSequence
    """
    rng = np.random.default_rng(seed)
    albedo, boxes = siding_albedo(height, width, seed=seed, window_grid=window_grid, return_windows=True)
    illum = day_illumination(height, width, n_images, seed=seed, clouds=clouds)
    images = illum * albedo[None]
    masks = np.zeros((n_images, height, width), bool)
    yy = np.arange(height)[:, None]
    xx = np.arange(width)[None, :]
    for t in rng.choice(n_images, size=min(transients, n_images), replace=False) if transients else []:
        # A standing figure: an ellipse body and a head, at a random place along the wall.
        cx = rng.uniform(0.1, 0.9) * width
        hgt = rng.uniform(0.35, 0.6) * height
        foot = height * rng.uniform(0.9, 1.0)
        body = ((xx - cx) / (0.09 * hgt)) ** 2 + ((yy - (foot - 0.4 * hgt)) / (0.4 * hgt)) ** 2 < 1.0
        head = (xx - cx) ** 2 + (yy - (foot - 0.9 * hgt)) ** 2 < (0.1 * hgt) ** 2
        fig = body | head
        colour = rng.choice([0.04, 0.9]) * np.array(rng.uniform(0.5, 1.0, 3))
        images[t][fig] = colour * illum[t][fig]
        masks[t] |= fig
    if open_windows and boxes:
        for t in rng.choice(n_images, size=min(open_windows, n_images), replace=False):
            r0, r1, c0, c1 = boxes[int(rng.integers(len(boxes)))]
            images[t, r0:r1, c0:c1] = 0.01 * illum[t, r0:r1, c0:c1] + 0.02
            masks[t, r0:r1, c0:c1] = True
    if noise:
        images *= 1.0 + noise * rng.standard_normal(images.shape).astype(np.float32)
        np.maximum(images, 0.0, out=images)
    if quantize_bits:
        scale = exposure if exposure is not None else 0.35 / float(np.median(images))
        top = 2**quantize_bits - 1
        images = np.round(np.clip(images * scale, 0.0, 1.0) * top) / top
    elif exposure is not None:
        images *= exposure
    return WallSequence(
        images=images.astype(np.float32, copy=False),
        albedo=albedo,
        illumination=illum,
        sun_directions=sun_path(n_images),
        transient_masks=masks,
        window_boxes=boxes,
    )
