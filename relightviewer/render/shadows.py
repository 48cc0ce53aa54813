"""Sun shadow maps: the orthographic light projection fitted to a scene, the casters and the
depth bias (pure numpy, no GL).

The renderer draws the casters' depth as seen from the sun into a square depth texture through
:func:`fit_sun_projection`'s ``light_view_proj`` and looks it up per pixel through
``texture_matrix`` (world → ``[0, 1]³`` shadow-map coordinates, ``shaders/include/sun.glsl``).

Fit (orthographic, looking along ``−s``, ``s`` the unit vector towards the sun):

* **depth range**: every corner of the whole scene's bounds, so every caster and receiver is
  inside the near and far planes;
* **footprint** (the map's x/y extent): the bounds of the geometry that can cast
  (:func:`caster_bounds`: the casting parts' triangles, less those lying in the scene's lowest
  horizontal plane — a ground cannot shadow anything while the sun is up, whether it is a part
  of its own or the floor of a model's mesh) and their shadow on the ground plane
  ``y = min y`` of the scene (the corners moved along ``−s`` to that plane: in the light's
  x/y these are the casters' own points, since a shadow lies along the light's rays — every
  receiver a caster can shade lies inside the casters' light-space extent), clipped to the
  whole scene's footprint.  A 120 m ground under a 36 m building, or a box on its own 100 m
  ground in one mesh, then does not waste the map's texels on ground no shadow reaches;
  receivers outside the footprint are lit (the shader treats coordinates outside ``[0, 1]`` as
  unshadowed), which is right because nothing casts a shadow there.

Bias (:func:`shadow_bias`), for a receiver whose normal ``n`` makes the angle θ with ``s``.  A
filter reading the map's texels up to ``R`` texels sideways from the lookup point sees the
receiver's own surface up to ``R · t · tan θ`` nearer the sun (``t`` = one texel in world
units).  Two offsets cover it:

* a **slope-scaled depth offset** of the depth pass, ``glPolygonOffset(f, u)``: the stored
  depth moves back by ``f · DZ`` (``DZ`` the largest depth slope per texel, ≥ ``t tan θ / √2``)
  plus ``u`` depth steps — the in-texel rasterisation difference, kept small (a large ``f``
  pushes steep casters back: peter-panning at the foot of walls under a high sun);
* a **normal offset** of the lookup point, ``p + n · (a sin θ + b) · t`` world units: moving
  ``δ`` along ``n`` brings the point ``δ / cos θ`` nearer the sun than its surface, which covers
  ``R t tan θ`` when ``a ≥ R − f/√2``.  On the receiver this moves the shadow by ``δ tan θ``,
  that is ``a sin²θ / cos θ · t`` — at most ``a`` texels of the map stretched over the
  receiver, the size of the filter itself.  ``a`` grows with the filter radius (the taps of a
  wide filter read far-off texels of the receiver); ``b`` holds smooth-normal deviations.

References
----------
L. Williams, "Casting curved shadows on curved surfaces", SIGGRAPH 1978 (shadow maps).
W. T. Reeves, D. H. Salesin and R. L. Cook, "Rendering antialiased shadows with depth maps",
SIGGRAPH 1987 (percentage-closer filtering).
D. Holbert, "Normal offset shadows", GDC 2011; "Saying goodbye to shadow acne", GDC 2012
poster (the normal offset scaled by the texel size and by sin θ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SunProjection", "ShadowBias", "fit_sun_projection", "box_corners", "caster_bounds", "shadow_bias",
           "shadow_casters", "single_tap", "POLYGON_OFFSET"]

#: Sun elevations below this sine are treated as grazing when projecting shadows to the ground
#: (the shadow would be unbounded; the footprint is then clipped to the scene).
_MIN_SIN_ELEVATION = 0.02

#: Slope-scaled depth offset of the depth pass, ``glPolygonOffset(factor, units)`` (module
#: docstring: the factor covers ``factor / √2`` texels of receiver slope).
POLYGON_OFFSET = (1.5, 2.0)
#: Margin of the normal offset's slope term, texels, over what the filter footprint needs.
_NORMAL_MARGIN = 0.5
#: The normal offset's constant term, texels (smooth normals deviate from the geometric one).
_NORMAL_CONSTANT = 0.25


@dataclass(frozen=True)
class SunProjection:
    """An orthographic sun projection.

    Attributes
    ----------
    light_view_proj : (4, 4) float32
        World → light clip space (``P @ V``, row-major; upload with ``OrbitCamera.gl_bytes``).
    texture_matrix : (4, 4) float32
        World → shadow-map coordinates ``[0, 1]³`` (x, y texture coordinates, z depth).
    texel_world : float
        World units (metres) covered by one texel of a map of ``size`` texels.
    depth_range : float
        World units between the near and far planes.
    """

    light_view_proj: np.ndarray
    texture_matrix: np.ndarray
    texel_world: float
    depth_range: float


def box_corners(lo, hi) -> np.ndarray:
    """The 8 corners ``(8, 3) float64`` of an axis-aligned box."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    idx = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=bool)
    return np.where(idx, hi, lo)


def _light_basis(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([0.0, 0.0, 1.0]) if abs(s[1]) > 0.99 else np.array([0.0, 1.0, 0.0])
    right = np.cross(helper, s)
    right /= np.linalg.norm(right)
    up = np.cross(s, right)
    return right, up


def fit_sun_projection(direction, scene_bounds, focus_bounds=None, size: int = 2048) -> SunProjection:
    """Fit the orthographic sun projection to a scene (see the module docstring).

    Parameters
    ----------
    direction : (3,) array_like
        Unit vector towards the sun, world axes.
    scene_bounds : (lo (3,), hi (3,))
        Bounds of every part (casters and receivers).
    focus_bounds : (lo, hi), optional
        Bounds of the geometry whose shadows matter — :func:`caster_bounds` (default:
        ``scene_bounds``).
    size : int
        Shadow-map size in texels (for :attr:`SunProjection.texel_world`).
    """
    s = np.asarray(direction, dtype=np.float64)
    s = s / np.linalg.norm(s)
    right, up = _light_basis(s)
    all_c = box_corners(*scene_bounds)
    focus_c = box_corners(*(focus_bounds if focus_bounds is not None else scene_bounds))
    ground_y = float(np.min(all_c[:, 1]))
    pts = [focus_c]
    if s[1] > _MIN_SIN_ELEVATION:
        t = (focus_c[:, 1] - ground_y) / s[1]
        pts.append(focus_c - t[:, None] * s)
    pts = np.concatenate(pts)
    basis = np.stack([right, up])
    fx = pts @ basis.T                      # (n, 2) footprint in light x/y
    ax = all_c @ basis.T
    lo2 = np.maximum(fx.min(axis=0), ax.min(axis=0))
    hi2 = np.minimum(fx.max(axis=0), ax.max(axis=0))
    extent = np.maximum(hi2 - lo2, 1e-6)
    pad = 0.01 * extent + 1e-4
    lo2, hi2 = lo2 - pad, hi2 + pad
    depth = -(all_c @ s)                    # distance along the light's travel
    d0, d1 = float(depth.min()), float(depth.max())
    dpad = 0.01 * max(d1 - d0, 1e-6) + 1e-4
    d0, d1 = d0 - dpad, d1 + dpad
    w = hi2 - lo2
    m = np.zeros((4, 4))
    m[0, :3] = 2.0 * right / w[0]
    m[0, 3] = -(hi2[0] + lo2[0]) / w[0]
    m[1, :3] = 2.0 * up / w[1]
    m[1, 3] = -(hi2[1] + lo2[1]) / w[1]
    m[2, :3] = -2.0 * s / (d1 - d0)
    m[2, 3] = -(d1 + d0) / (d1 - d0)
    m[3, 3] = 1.0
    bias = np.array([[0.5, 0, 0, 0.5], [0, 0.5, 0, 0.5], [0, 0, 0.5, 0.5], [0, 0, 0, 1.0]])
    return SunProjection(
        light_view_proj=m.astype(np.float32),
        texture_matrix=(bias @ m).astype(np.float32),
        texel_world=float(max(w[0], w[1]) / size),
        depth_range=float(d1 - d0),
    )


def caster_bounds(parts, casters, scene_bounds):
    """Bounds ``(lo (3,), hi (3,))`` float64 of the triangles of the parts ``casters`` (indices
    into ``parts``) that can cast, or ``None`` when none can: a triangle whose three corners lie
    in the scene's lowest horizontal plane is left out (no point of the scene is below it, so
    no ray towards a sun above the horizon meets it) — the ground of a model that is one mesh
    with its ground, which would otherwise spread the map over the whole ground."""
    lo_scene, hi_scene = (np.asarray(b, np.float64) for b in scene_bounds)
    eps = 1e-6 * max(float(np.max(hi_scene - lo_scene)), 1.0)
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i in casters:
        part = parts[i]
        pos = np.asarray(part.positions, np.float64)
        tri = np.asarray(part.indices, np.int64).reshape(-1, 3)
        if not tri.size:
            continue
        raised = (pos[tri, 1] > lo_scene[1] + eps).any(axis=1)
        if not raised.any():
            continue
        used = pos[np.unique(tri[raised])]
        lo, hi = np.minimum(lo, used.min(axis=0)), np.maximum(hi, used.max(axis=0))
    return None if not np.isfinite(lo).all() else (lo, hi)


@dataclass(frozen=True)
class ShadowBias:
    """Bias of a shadow lookup (module docstring).

    Attributes
    ----------
    polygon_offset : (factor, units)
        ``glPolygonOffset`` of the depth pass.
    normal_offset : (a, b)
        The lookup moves ``(a · sin θ + b) · texel`` world units along the normal.
    """

    polygon_offset: tuple[float, float]
    normal_offset: tuple[float, float]


def single_tap(softness: float) -> bool:
    """Whether the filter for ``RenderSettings.shadow_softness`` is one hardware-compared 2×2
    tap (softness ≤ 1: its bilinear footprint is the 1-texel filter) rather than four such taps
    ``softness / 2`` texels from the lookup point on the diagonals."""
    return float(softness) <= 1.0


def shadow_bias(softness: float) -> ShadowBias:
    """The bias for the filter of ``RenderSettings.shadow_softness`` (:func:`single_tap`).

    The filter reads texel centres up to ``R = √2 (1 + r)`` texels from the lookup point (the
    2×2 footprint of a bilinear tap, ``r = softness / 2`` the taps' offset along each axis, 0
    for one tap); the normal offset's slope term covers what the polygon offset does not:
    ``a = R − factor / √2 + margin``."""
    factor, units = POLYGON_OFFSET
    r = 0.0 if single_tap(softness) else 0.5 * float(softness)
    reach = np.sqrt(2.0) * (1.0 + r)
    a = max(reach - factor / np.sqrt(2.0), 0.0) + _NORMAL_MARGIN
    return ShadowBias((factor, units), (float(a), _NORMAL_CONSTANT))


def _solid(parts, indices, extent: float) -> bool:
    """Whether the vertices of ``parts[indices]`` span three dimensions (not one plane or line):
    the smallest principal spread is over 1 % of ``extent``."""
    pos = np.concatenate([np.asarray(parts[i].positions, np.float64) for i in indices])
    if len(pos) < 4 or extent <= 0:
        return False
    cov = np.cov((pos - pos.mean(axis=0)).T)
    return bool(np.sqrt(max(float(np.linalg.eigvalsh(cov)[0]), 0.0)) > 0.01 * extent)


def shadow_casters(parts, part_bounds, scene_bounds, sun_world, material_override: str | None = None) -> tuple:
    """Indices of the parts drawn into the shadow map.

    Every material but glass is opaque to the sun.  A flat part lying in the scene's lowest
    horizontal plane (the ground) cannot shadow anything while the sun is above the horizon —
    every point of the scene is at or above it and its ray to the sun goes up — so it is left
    out (on llvmpipe it would be most of the map's fragments).

    Glass transmits the sun, so a free-standing pane casts no shadow.  A glass part inside the
    bounds of the opaque casters, where those span a volume (not one plane), is a building's window: the sun
    through it lights a room the model does not hold (the glass shader shows that interior as
    a dark, tinted one), and it must not come out through the window on the other side onto
    the ground — with the windows left out, a hollow building shell let lit stripes through
    aligned front and back windows into its own shadow at a low sun (issue 12's "acne" repro,
    ``render --sun-shadows --camera 30,15`` under rooitou_park, 10.5° up).  Such a window
    casts like the wall it is set in.

    Parameters
    ----------
    parts : sequence of Part
    part_bounds : sequence of (lo (3,), hi (3,))
        Bounds of each part's positions.
    scene_bounds : (lo (3,), hi (3,))
    sun_world : (3,) array_like
        Unit vector towards the sun, world axes.
    material_override : str, optional
        ``RenderSettings.material_override`` (every part drawn as that type).
    """
    lo_scene, hi_scene = (np.asarray(b, np.float64) for b in scene_bounds)
    eps = 1e-6 * max(float(np.max(hi_scene - lo_scene)), 1.0)
    above = float(sun_world[1]) > 0.0

    def glass(part) -> bool:
        return (material_override if material_override is not None else part.material.type) == "glass"

    bounds = [tuple(np.asarray(b, np.float64) for b in pb) for pb in part_bounds]
    ground = [above and hi[1] - lo[1] <= eps and lo[1] <= lo_scene[1] + eps for lo, hi in bounds]
    opaque = [i for i, part in enumerate(parts) if not glass(part) and not ground[i]]
    windows: set[int] = set()
    if opaque:
        lo_o = np.min([bounds[i][0] for i in opaque], axis=0)
        hi_o = np.max([bounds[i][1] for i in opaque], axis=0)
        if _solid(parts, opaque, float(np.max(hi_o - lo_o))):
            windows = {i for i, part in enumerate(parts) if glass(part) and not ground[i]
                       and (bounds[i][0] >= lo_o - eps).all() and (bounds[i][1] <= hi_o + eps).all()}
    return tuple(i for i in range(len(parts)) if i in windows or i in opaque)
