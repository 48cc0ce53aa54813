"""Lighting data for the GPU: probes as float32 cube maps and SH irradiance coefficients.

Pure numpy (no GL).  The renderer uploads what these return:

- :func:`probe_to_cube` — any probe (lat-long, cube, or a layout the probe module converts) as a
  ``(6, N, N, 3) float32`` cube in the OpenGL face order of shared/DESIGN.md; it uses
  ``relightviewer.probe.convert.convert_probe`` when that module is installed and otherwise a
  bilinear lat-long sampler over ``relightviewer.probe.layouts``.
- :func:`irradiance_sh9` — the 9 order-2 SH coefficients of the irradiance E (Ramamoorthi &
  Hanrahan 2001) of a cube map, integrated over the exact texel solid angles in float64, with
  the cosine-lobe factors ``Â_0 = π, Â_1 = 2π/3, Â_2 = π/4`` applied, so that
  ``E(n) = Σ_i c_i Y_i(n)`` and a constant radiance ``c`` gives ``E = π c``.
  ``shaders/include/sh.glsl`` evaluates the same basis (:func:`sh9_basis`) per pixel.

References
----------
R. Ramamoorthi and P. Hanrahan, "An efficient representation for irradiance environment maps",
SIGGRAPH 2001.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import ShapeMismatchError
from relightviewer.probe.layouts import cube_directions, cube_solid_angles, direction_to_latlong

__all__ = [
    "probe_to_cube",
    "latlong_bilinear",
    "irradiance_sh9",
    "sh9_project",
    "sh9_basis",
    "sh9_irradiance",
    "yaw_matrix",
    "default_cube_size",
    "SH_BAND_FACTORS",
]

#: Cosine-lobe convolution factors Â_l for l = 0, 1, 2 (Ramamoorthi & Hanrahan 2001, eq. 8).
SH_BAND_FACTORS = (np.pi, 2.0 * np.pi / 3.0, np.pi / 4.0)
_BAND = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])


def sh9_basis(d: np.ndarray) -> np.ndarray:
    """Real SH basis up to order 2 at unit directions ``(..., 3)`` → ``(..., 9) float64``.

    Order: Y00, Y1-1 (y), Y10 (z), Y11 (x), Y2-2 (xy), Y2-1 (yz), Y20 (3z²−1), Y21 (xz), Y22 (x²−y²).
    """
    d = np.asarray(d, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack(
        [
            np.full_like(x, 0.282094791773878),
            0.488602511902920 * y,
            0.488602511902920 * z,
            0.488602511902920 * x,
            1.092548430592079 * x * y,
            1.092548430592079 * y * z,
            0.315391565252520 * (3.0 * z * z - 1.0),
            1.092548430592079 * x * z,
            0.546274215296040 * (x * x - y * y),
        ],
        axis=-1,
    )


def irradiance_sh9(cube: np.ndarray) -> np.ndarray:
    """SH coefficients of the irradiance of a cube map: ``(9, 3) float32`` (see module docstring)."""
    cube = np.asarray(cube)
    if cube.ndim != 4 or cube.shape[0] != 6 or cube.shape[1] != cube.shape[2] or cube.shape[3] != 3:
        raise ShapeMismatchError(f"expected a (6, N, N, 3) cube map, got shape {cube.shape}")
    n = cube.shape[1]
    basis = sh9_basis(cube_directions(n))  # (6, N, N, 9)
    weights = cube_solid_angles(n)[..., None]  # (6, N, N, 1)
    radiance = np.einsum("fijk,fijc->kc", basis * weights, cube.astype(np.float64))
    factors = np.asarray(SH_BAND_FACTORS)[_BAND][:, None]
    return (radiance * factors).astype(np.float32)


def sh9_irradiance(coeffs: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Evaluate ``E(n) = max(Σ c_i Y_i(n), 0)`` for normals ``(..., 3)`` → ``(..., 3) float64``
    (the numpy twin of ``sh_irradiance`` in shaders/include/sh.glsl)."""
    return np.maximum(sh9_basis(normals) @ np.asarray(coeffs, dtype=np.float64), 0.0)


def latlong_bilinear(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a lat-long map ``(H, W, 3)`` at directions ``(..., 3)`` (wraps in φ,
    clamps at the poles) → ``(..., 3) float32``."""
    h, w = image.shape[:2]
    x, y = direction_to_latlong(d, h, w)
    x, y = x - 0.5, np.clip(y - 0.5, 0.0, h - 1.0)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    y1 = np.minimum(y0 + 1, h - 1)
    x0w, x1w = x0 % w, (x0 + 1) % w
    img = np.asarray(image, dtype=np.float64)
    top = img[y0, x0w] * (1 - fx) + img[y0, x1w] * fx
    bottom = img[y1, x0w] * (1 - fx) + img[y1, x1w] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float32)


def default_cube_size(image: np.ndarray) -> int:
    """Cube face size matching a lat-long's resolution: ``W / 4`` (8 … 1024)."""
    if image.ndim == 4:
        return int(image.shape[1])
    return int(np.clip(image.shape[1] // 4, 8, 1024))


def probe_to_cube(image: np.ndarray, layout: str | None = None, size: int | None = None) -> np.ndarray:
    """Any probe as a float32 cube ``(6, N, N, 3)``.

    Parameters
    ----------
    image : ndarray
        ``(H, 2H, 3)`` lat-long, ``(6, N, N, 3)`` cube, or an image in ``layout``.
    layout : str, optional
        Source layout name of the probe module (``"latlong"``, ``"angular"``, ``"mirrorball"``,
        ``"cross-h"``, ...); detected from the shape when omitted (4-D → cube, 2:1 → lat-long).
    size : int, optional
        Cube face size (default :func:`default_cube_size`).
    """
    image = np.asarray(image)
    if image.ndim == 4:
        if image.shape[0] != 6 or image.shape[1] != image.shape[2] or image.shape[3] != 3:
            raise ShapeMismatchError(f"expected a (6, N, N, 3) cube map, got shape {image.shape}")
        if layout not in (None, "cube"):
            raise ShapeMismatchError(f"a 4-D array is a cube map, not layout {layout!r}")
        cube = image
        if size is not None and size != image.shape[1]:
            raise ShapeMismatchError(f"cube map has face size {image.shape[1]}, {size} requested")
        return np.ascontiguousarray(cube, dtype=np.float32)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ShapeMismatchError(f"expected an (H, W, 3) probe image, got shape {image.shape}")
    if layout is None:
        if image.shape[1] != 2 * image.shape[0]:
            raise ShapeMismatchError(
                f"cannot tell the layout of a {image.shape[1]}x{image.shape[0]} probe (lat-long is 2:1); name it"
            )
        layout = "latlong"
    size = size or default_cube_size(image)
    try:
        from relightviewer.probe.convert import convert_probe
    except ImportError:
        convert_probe = None
    if convert_probe is not None:
        return np.ascontiguousarray(convert_probe(image, layout, "cube", size), dtype=np.float32)
    if layout != "latlong":
        raise ShapeMismatchError(f"probe layout {layout!r} needs relightviewer.probe.convert (not installed)")
    return latlong_bilinear(image, cube_directions(size))


def yaw_matrix(yaw_degrees: float) -> np.ndarray:
    """World → probe rotation ``(3, 3) float32`` for an environment turned by ``yaw`` about +Y.

    Turning the environment by +yaw (counter-clockwise seen from above) means a world direction
    looks up the probe at the direction turned by −yaw.
    """
    a = np.radians(-float(yaw_degrees))
    c, s = np.cos(a), np.sin(a)
    # rotation about +Y by angle a (right-handed): x' = c x + s z, z' = -s x + c z
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=np.float32)


def sh9_project(cube: np.ndarray) -> np.ndarray:
    """Plain SH projection ``(9, 3) float32`` of a cube map (no cosine-lobe factors).

    Projecting a *diffuse* (irradiance) cube map gives the coefficients of E directly, since E is
    band-limited to order 2 to within about 1 % (Ramamoorthi & Hanrahan 2001).
    """
    cube = np.asarray(cube)
    if cube.ndim != 4 or cube.shape[0] != 6 or cube.shape[1] != cube.shape[2] or cube.shape[3] != 3:
        raise ShapeMismatchError(f"expected a (6, N, N, 3) cube map, got shape {cube.shape}")
    n = cube.shape[1]
    basis = sh9_basis(cube_directions(n)) * cube_solid_angles(n)[..., None]
    return np.einsum("fijk,fijc->kc", basis, cube.astype(np.float64)).astype(np.float32)
