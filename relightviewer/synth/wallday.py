"""Render a facade with real relief under a sky model: the "wall photos through a day".

The facade is a height field over the wall plane (metres along the outward normal): 0 on the
wall, ``−reveal_depth`` on the glass and door panels at the back of the openings, and
``+sill_projection`` on the sills.  It is seen orthographically from the front (the view a
rectified photograph gives), so every visible surface faces the outward normal ``n`` and the
image of a Lambertian facade of albedo ρ is

    L(p) = ρ(p) / π · [ E_sun V_sun(p) max(0, n·l) + Σ_k V_k(p) ∫_cell_k L_sky(ω) max(0, n·ω) dω ]

with ``V`` the visibility of a direction from ``p`` over the height field (a ray march: sun
shadows of sills, reveals and window heads, and the sky/ground occlusion inside the recesses).
The sky integral uses a coarse lat-long partition of the sphere (``sky_rows`` rows; each cell's
unoccluded contribution is integrated with ``cell_samples``² sub-samples, visibility is taken
at the cell centre); the sun is a directional light of irradiance ``L_sun Ω_sun`` whose
shadow is anti-aliased by marching on a ``sun_supersample``-times finer height field.
Trees of the site (:func:`relightviewer.synth.textures.site_trees`) may be given as occluders:
spherical canopies of extinction ``canopy_extinction`` per metre, so a ray through a canopy's
chord ``c`` keeps ``exp(−σ c)`` of the sun (soft, leafy shadow edges).  They cast moving sun
shadows on the wall; their occlusion of the sky and the ground (a few per cent of the hemisphere
for trees 6 m away) is neglected.  Interreflections between the wall and its relief are
neglected too (a few per cent in the recesses).  Everything is deterministic.

The result is in the radiance unit of :mod:`relightviewer.synth.sky` (10⁴ cd/m²).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from relightviewer.errors import InputError
from relightviewer.progress import ProgressFn, report
from relightviewer.synth.building import BuildingSpec, Facade
from relightviewer.synth.sky import SkyModel
from relightviewer.synth.textures import facade_pixel_grid, wall_albedo

__all__ = [
    "relief_heightfield",
    "march_visibility",
    "sky_cells",
    "tree_transmittance",
    "WallRenderer",
    "perspective_photo",
]


def relief_heightfield(facade: Facade, spec: BuildingSpec, pixel_size: float) -> np.ndarray:
    """Height of the facade relief ``(H, W) float64`` in metres along the outward normal.

    Pixel centres as in :func:`relightviewer.synth.textures.facade_pixel_grid` (row 0 = top).
    """
    lay = facade.layout
    s, t = facade_pixel_grid(lay, pixel_size)
    h = np.zeros(s.shape)
    for o in lay.openings:
        h[(s >= o.s0) & (s < o.s1) & (t >= o.t0) & (t < o.t1)] = -spec.reveal_depth
    for s0, s1, t0, t1 in lay.sills(spec):
        h[(s >= s0) & (s < s1) & (t >= t0) & (t < t1)] = spec.sill_projection
    return h


def march_visibility(
    height: np.ndarray, pixel_size: float, direction: np.ndarray, max_distance: float = 2.0
) -> np.ndarray:
    """Visibility ``(H, W) bool`` of a facade-local direction over a height field.

    Parameters
    ----------
    height : (H, W) float64
        Height field in metres (row 0 at the top, columns left to right).
    pixel_size : float
        Metres per pixel.
    direction : (3,) array_like
        ``(s, t, n)`` components (right, up, out).  ``n <= 0`` (behind the wall plane) is
        invisible everywhere.
    max_distance : float
        Longest horizontal travel (metres) of the march; beyond it nothing is higher than the
        relief's range allows to matter.

    Notes
    -----
    A ray from a pixel at height ``h₀`` is blocked when the height field at ``k`` pixel steps
    along the projected direction exceeds ``h₀ + k·Δ`` (``Δ`` the ray's rise per step).
    Samples are nearest-pixel; outside the image nothing blocks (the wall ends at the
    parapet, the corners and the ground).
    """
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    rows, cols = height.shape
    if d[2] <= 0.0:
        return np.zeros(height.shape, dtype=bool)
    lateral = float(np.hypot(d[0], d[1]))
    if lateral < 1e-9:
        return np.ones(height.shape, dtype=bool)
    rise = pixel_size * d[2] / lateral  # metres of rise per pixel of travel
    span = float(height.max() - height.min())
    steps = int(min(np.ceil(span / rise) if span > 0 else 0, np.ceil(max_distance / pixel_size)))
    visible = np.ones(height.shape, dtype=bool)
    if steps == 0:
        return visible
    pad = steps + 1
    padded = np.full((rows + 2 * pad, cols + 2 * pad), -np.inf)
    padded[pad:-pad, pad:-pad] = height
    du, dv = d[0] / lateral, -d[1] / lateral  # columns right, rows down
    for k in range(1, steps + 1):
        dr = int(round(k * dv))
        dc = int(round(k * du))
        sample = padded[pad + dr : pad + dr + rows, pad + dc : pad + dc + cols]
        visible &= sample <= height + k * rise + 1e-9
    return visible


def sky_cells(
    model: SkyModel, normal: np.ndarray, rows: int = 16, samples: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """Partition the sphere into a ``rows × 2·rows`` lat-long grid; per cell, its centre direction
    ``(K, 3)`` and its unoccluded irradiance contribution ``(K, 3)``
    ``∫_cell L(ω) max(0, n·ω) dω`` (sky and ground, no sun), for the cells that face ``normal``.
    """
    cols = 2 * rows
    n = np.asarray(normal, dtype=np.float64)
    sub = (np.arange(samples) + 0.5) / samples
    v = (np.arange(rows)[:, None] + sub[None, :]).reshape(-1) / rows  # (rows·samples,)
    u = (np.arange(cols)[:, None] + sub[None, :]).reshape(-1) / cols
    theta = np.pi * v[:, None]
    phi = 2.0 * np.pi * (u[None, :] - 0.5)
    dirs = np.stack(np.broadcast_arrays(np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)),
                    axis=-1)
    domega = (np.pi / (rows * samples)) * (2.0 * np.pi / (cols * samples)) * np.sin(theta)
    weight = np.maximum(dirs @ n, 0.0) * domega  # (R·s, C·s)
    contrib = model.radiance(dirs) * weight[..., None]
    contrib = contrib.reshape(rows, samples, cols, samples, 3).sum(axis=(1, 3))
    tc = np.pi * (np.arange(rows) + 0.5) / rows
    pc = 2.0 * np.pi * ((np.arange(cols) + 0.5) / cols - 0.5)
    centres = np.stack(
        np.broadcast_arrays(np.sin(tc)[:, None] * np.sin(pc)[None, :], np.cos(tc)[:, None],
                            -np.sin(tc)[:, None] * np.cos(pc)[None, :]), axis=-1)
    facing = weight.reshape(rows, samples, cols, samples).sum(axis=(1, 3)) > 0
    return centres[facing], contrib[facing]


def tree_transmittance(points: np.ndarray, direction: np.ndarray, trees: np.ndarray, extinction: float) -> np.ndarray:
    """Fraction ``(...)`` of a beam towards ``direction`` that passes the tree canopies from ``points``.

    Parameters
    ----------
    points : (..., 3) float64
        World positions.
    direction : (3,) float64
        Unit direction towards the light.
    trees : (N, 4) float64
        Canopies ``x, y_centre, z, radius`` (metres).
    extinction : float
        Canopy extinction coefficient σ (1/m); a chord of length ``c`` transmits ``exp(−σ c)``.
    """
    p = np.asarray(points, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    optical = np.zeros(p.shape[:-1])
    for x, yc, z, r in np.asarray(trees, dtype=np.float64).reshape(-1, 4):
        v = np.array([x, yc, z]) - p
        b = v @ d
        miss2 = np.einsum("...i,...i->...", v, v) - b * b
        chord = 2.0 * np.sqrt(np.maximum(r * r - miss2, 0.0))
        optical += np.where(b > 0.0, chord, 0.0)
    return np.exp(-extinction * optical)


@dataclass
class WallRenderer:
    """Renders one facade (relief, true albedo) under any :class:`SkyModel`.

    The sky visibility of every pixel for every sky cell is computed once (it depends on the
    geometry only); each :meth:`render` then costs one matrix product plus one sun march.

    Parameters
    ----------
    facade : Facade
        Which wall (its layout and orientation).
    spec : BuildingSpec
    pixel_size : float
        Metres per pixel of the rendered images (and of the albedo map).
    albedo : (H, W, 3) float32, optional
        Defaults to :func:`relightviewer.synth.textures.wall_albedo` of the layout.
    sky_rows, cell_samples, sun_supersample, max_distance
        Accuracy knobs, see the module docstring.
    trees : (N, 4) float64, optional
        Tree canopies ``x, y_centre, z, radius`` that cast sun shadows on the wall.
    canopy_extinction : float
        σ of the canopies (1/m); the default 0.5 lets ~5 % of the sun through a 6 m canopy.
    """

    facade: Facade
    spec: BuildingSpec = field(default_factory=BuildingSpec)
    pixel_size: float = 0.05
    albedo: np.ndarray | None = None
    sky_rows: int = 16
    cell_samples: int = 6
    sun_supersample: int = 2
    max_distance: float = 2.0
    trees: np.ndarray | None = None
    canopy_extinction: float = 0.5
    progress: ProgressFn | None = None

    def __post_init__(self) -> None:
        if self.pixel_size <= 0:
            raise InputError(f"pixel size must be positive, got {self.pixel_size}")
        self.height = relief_heightfield(self.facade, self.spec, self.pixel_size)
        if self.albedo is None:
            self.albedo = wall_albedo(self.facade.layout, self.spec, self.pixel_size)
        if self.albedo.shape[:2] != self.height.shape:
            raise InputError(f"albedo shape {self.albedo.shape[:2]} does not match the facade {self.height.shape}")
        self.fine_height = relief_heightfield(self.facade, self.spec, self.pixel_size / self.sun_supersample)
        s, t = facade_pixel_grid(self.facade.layout, self.pixel_size)
        self.points = self.facade.to_world(s, t, self.height)  # (H, W, 3) metres
        if self.trees is not None:
            trees = np.asarray(self.trees, dtype=np.float64).reshape(-1, 4)
            # Only canopies reaching in front of the wall plane can shadow it.
            ahead = (trees[:, [0, 1, 2]] - self.facade.origin) @ self.facade.normal > -trees[:, 3]
            self.trees = trees[ahead]
        self._visibility: tuple[np.ndarray, np.ndarray] | None = None
        self._cell_dirs: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.height.shape

    def _sky_visibility(self, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Visibility of each sky-cell centre (world directions) from every pixel, deduplicated.

        Returns ``(patterns (U, K) float64, inverse (H·W,) int)``: pixel ``p`` sees cell ``k``
        iff ``patterns[inverse[p], k]``.  The facade repeats one window layout, so the number
        ``U`` of distinct visibility patterns is small and a render costs ``U × K``, not
        ``H·W × K``.
        """
        local = self.facade.to_local(dirs)
        vis = np.empty((self.height.size, len(local)), dtype=bool)
        for k, d in enumerate(local):
            vis[:, k] = march_visibility(self.height, self.pixel_size, d, self.max_distance).reshape(-1)
            report(self.progress, (k + 1) / len(local), f"{self.facade.name} wall: sky visibility")
        packed = np.packbits(vis, axis=1)
        unique, first, inverse = np.unique(packed, axis=0, return_index=True, return_inverse=True)
        del unique
        return vis[first].astype(np.float64), inverse.reshape(-1)

    def irradiance(self, model: SkyModel) -> np.ndarray:
        """Irradiance ``(H, W, 3) float64`` on the facade (radiance unit × sr)."""
        dirs, contrib = sky_cells(model, self.facade.normal, self.sky_rows, self.cell_samples)
        e = np.zeros((self.height.size, 3))
        if not np.any(contrib):
            dirs, contrib = dirs[:0], contrib[:0]  # black sky: no visibility to compute
        elif self._visibility is None or self._cell_dirs is None or not np.array_equal(dirs, self._cell_dirs):
            self._cell_dirs = dirs
            self._visibility = self._sky_visibility(dirs)
        if len(dirs):
            patterns, inverse = self._visibility
            e = (patterns @ contrib)[inverse]
        e = e.reshape(self.height.shape + (3,))
        if model.sun_direction is not None and model.sun_radiance is not None:
            local = self.facade.to_local(model.sun_direction)
            cos = float(local[2])
            if cos > 0:
                vis = march_visibility(self.fine_height, self.pixel_size / self.sun_supersample, local,
                                       self.max_distance)
                f = self.sun_supersample
                vis = vis.reshape(self.height.shape[0], f, self.height.shape[1], f).mean(axis=(1, 3))
                if self.trees is not None and len(self.trees):
                    # Canopy shadows are soft: evaluated at the pixel centres.
                    vis = vis * tree_transmittance(self.points, model.sun_direction, self.trees,
                                                   self.canopy_extinction)
                e += vis[..., None] * (model.sun_irradiance_normal() * cos)
        return e

    def render(self, model: SkyModel) -> np.ndarray:
        """Radiance image ``(H, W, 3) float32`` of the Lambertian facade under ``model``."""
        return (self.albedo.astype(np.float64) * self.irradiance(model) / np.pi).astype(np.float32)


def perspective_photo(
    image: np.ndarray,
    facade: Facade,
    pixel_size: float,
    camera: np.ndarray,
    size: tuple[int, int] = (800, 450),
    fov_deg: float = 60.0,
    background: float = 0.0,
    supersample: int = 2,
) -> tuple[np.ndarray, np.ndarray]:
    """A pinhole photograph of a rendered facade, for testing rectification.

    The facade image (as from :meth:`WallRenderer.render`) is treated as painted on the wall
    plane: relief parallax is not simulated, so rectifying the photo with the returned corners
    should give the facade image back up to resampling.

    Parameters
    ----------
    image : (H, W, 3) float
        Facade image, row 0 at the top, ``pixel_size`` metres per pixel.
    facade : Facade
    camera : (3,) float
        Camera position (world, metres), in front of the facade; it looks at the facade's centre
        with +Y up.
    size : (width, height)
        Photo size in pixels.
    fov_deg : float
        Horizontal field of view.
    background : float
        Value of pixels that miss the facade.
    supersample : int
        Samples per axis per photo pixel (box filtered).

    Returns
    -------
    photo : (height, width, 3) float32
    corners : (4, 2) float64
        ``x, y`` photo coordinates (origin at the top-left corner of the top-left pixel) of the
        facade's top-left, top-right, bottom-right, bottom-left corners, as
        :func:`relightviewer.intrinsic.rectify` takes them.
    """
    lay = facade.layout
    cam = np.asarray(camera, dtype=np.float64)
    if (cam - facade.origin) @ facade.normal <= 0:
        raise InputError("the camera must stand in front of the facade")
    centre = facade.to_world(lay.length / 2, lay.height / 2, 0.0)
    fwd = centre - cam
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    w, h = size
    focal = 0.5 * w / np.tan(np.radians(fov_deg) / 2)
    sub = (np.arange(supersample) + 0.5) / supersample
    xs = (np.arange(w)[:, None] + sub[None, :]).reshape(-1)
    ys = (np.arange(h)[:, None] + sub[None, :]).reshape(-1)
    px, py = np.meshgrid(xs - w / 2, ys - h / 2)
    rays = fwd * focal + px[..., None] * right - py[..., None] * up
    denom = rays @ facade.normal
    lam = ((facade.origin - cam) @ facade.normal) / np.where(np.abs(denom) > 1e-12, denom, np.nan)
    hit = cam + lam[..., None] * rays
    local = (hit - facade.origin) @ np.stack([facade.axis_s, np.array([0.0, 1.0, 0.0])]).T
    col = local[..., 0] / pixel_size - 0.5
    row = (lay.height - local[..., 1]) / pixel_size - 0.5
    rows, cols = image.shape[:2]
    inside = (lam > 0) & (col >= -0.5) & (col <= cols - 0.5) & (row >= -0.5) & (row <= rows - 0.5)
    c0 = np.clip(np.floor(col), 0, cols - 2).astype(int)
    r0 = np.clip(np.floor(row), 0, rows - 2).astype(int)
    fc = np.clip(np.nan_to_num(col) - c0, 0.0, 1.0)[..., None]
    fr = np.clip(np.nan_to_num(row) - r0, 0.0, 1.0)[..., None]
    img = np.asarray(image, dtype=np.float64)
    val = ((1 - fr) * ((1 - fc) * img[r0, c0] + fc * img[r0, c0 + 1])
           + fr * ((1 - fc) * img[r0 + 1, c0] + fc * img[r0 + 1, c0 + 1]))
    val = np.where(inside[..., None], val, background)
    photo = val.reshape(h, supersample, w, supersample, 3).mean(axis=(1, 3))
    corners_world = facade.to_world(np.array([0.0, lay.length, lay.length, 0.0]),
                                    np.array([lay.height, lay.height, 0.0, 0.0]), np.zeros(4))
    v = corners_world - cam
    depth = v @ fwd
    corners = np.stack([w / 2 + focal * (v @ right) / depth, h / 2 - focal * (v @ up) / depth], axis=-1)
    return photo.astype(np.float32), corners
