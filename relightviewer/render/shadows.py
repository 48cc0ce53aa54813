"""Sun shadow maps: the orthographic light projection fitted to a scene (pure numpy, no GL).

The renderer draws the scene's depth as seen from the sun into a square depth texture through
:func:`fit_sun_projection`'s ``light_view_proj`` and looks it up per pixel through
``texture_matrix`` (world → ``[0, 1]³`` shadow-map coordinates, ``shaders/include/sun.glsl``).

Fit (orthographic, looking along ``−s``, ``s`` the unit vector towards the sun):

* **depth range**: every corner of the whole scene's bounds, so every caster and receiver is
  inside the near and far planes;
* **footprint** (the map's x/y extent): the focus parts' bounds (the building) plus their
  shadow cast on the ground plane ``y = min y`` of the scene (the corners moved along ``−s`` to
  that plane), clipped to the whole scene's footprint.  A 120 m ground under a 36 m building
  then does not waste the map's texels on ground no shadow reaches; receivers outside the
  footprint are lit (the shader treats coordinates outside ``[0, 1]`` as unshadowed), which is
  right because nothing casts a shadow there.

References
----------
L. Williams, "Casting curved shadows on curved surfaces", SIGGRAPH 1978 (shadow maps).
W. T. Reeves, D. H. Salesin and R. L. Cook, "Rendering antialiased shadows with depth maps",
SIGGRAPH 1987 (percentage-closer filtering).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SunProjection", "fit_sun_projection", "box_corners", "shadow_casters"]

#: Sun elevations below this sine are treated as grazing when projecting shadows to the ground
#: (the shadow would be unbounded; the footprint is then clipped to the scene).
_MIN_SIN_ELEVATION = 0.02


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
        Bounds of the parts whose shadows matter (default: ``scene_bounds``).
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


def shadow_casters(parts, part_bounds, scene_bounds, sun_world, material_override: str | None = None) -> tuple:
    """Indices of the parts drawn into the shadow map.

    Glass parts do not cast: a window transmits most of the sun (the wall or the interior behind
    it casts the shadow); every other material is opaque to the sun.  A flat part lying in the
    scene's lowest horizontal plane (the ground) cannot shadow anything while the sun is above the
    horizon — every point of the scene is at or above it and its ray to the sun goes up — so it is
    left out (on llvmpipe it would be most of the map's fragments).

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
    return tuple(
        i for i, (part, (lo, hi)) in enumerate(zip(parts, part_bounds, strict=True))
        if (material_override if material_override is not None else part.material.type) != "glass"
        and not (above and hi[1] - lo[1] <= eps and lo[1] <= lo_scene[1] + eps)
    )
