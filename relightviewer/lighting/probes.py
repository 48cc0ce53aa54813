"""Probes as the renderer needs them: float32 cube maps, SH irradiance, the sun split off.

Pure numpy (no GL), thin adapters over the probe and diffuse modules, used by the lighting
session (:mod:`relightviewer.lighting.session`), whose frames the renderer uploads and draws:

- :func:`probe_to_cube` — any probe (lat-long, cube, cross, strip, angular, mirror ball) as a
  ``(6, N, N, 3) float32`` cube in the OpenGL face order of shared/DESIGN.md, through
  :func:`relightviewer.probe.convert.convert_probe` (power-preserving, sun-safe).
- :func:`probe_irradiance_sh` — the 9 order-2 SH coefficients of the irradiance E
  (Ramamoorthi & Hanrahan 2001) through :mod:`relightviewer.diffuse.sh` (``sh_project`` +
  ``sh_irradiance_coeffs``, the project's one SH basis), so that ``E(n) = Σ_k c_k Y_k(n)`` and a
  constant radiance ``c`` gives ``E = π c``.  ``shaders/include/sh.glsl`` evaluates the same
  basis per pixel; :func:`relightviewer.diffuse.sh.sh_evaluate` is its numpy twin.
- :func:`split_probe_sun` — the sun split off a probe for the shadowed sun light: the sun-free
  remainder as a cube, the remainder's SH irradiance and the :class:`~relightviewer.diffuse.sun.SunInfo`
  (pure CPU, so a GUI worker can run it and hand the result to the lighting session).

References
----------
R. Ramamoorthi and P. Hanrahan, "An efficient representation for irradiance environment maps",
SIGGRAPH 2001.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import ShapeMismatchError

__all__ = [
    "guess_layout",
    "probe_to_cube",
    "probe_to_latlong",
    "probe_irradiance_sh",
    "diffuse_map_sh",
    "yaw_matrix",
    "split_probe_sun",
    "default_cube_size",
    "SH_WINDOW",
]

#: Default SH window: the weakest Hann window keeping E >= 0 (a sun rings negative otherwise).
SH_WINDOW = "dering"


def guess_layout(image: np.ndarray, layout: str | None = None) -> str:
    """The layout of a probe array: ``layout`` if given, ``"cube"`` for ``(6, N, N, 3)``, else
    from the shape (:func:`relightviewer.probe.io.detect_layout`)."""
    if layout is not None:
        return layout
    image = np.asarray(image)
    if image.ndim == 4:
        return "cube"
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ShapeMismatchError(f"expected an (H, W, 3) probe image or a (6, N, N, 3) cube, got {image.shape}")
    from relightviewer.probe.io import detect_layout

    return detect_layout(image.shape)


def default_cube_size(image: np.ndarray, layout: str) -> int:
    """Cube face size keeping the probe's resolution: lat-long ``W / 4``, a cube's own (8 … 1024)."""
    image = np.asarray(image)
    if layout in ("cube", "faces"):
        return int(image.shape[1])
    if layout == "latlong":
        return int(np.clip(image.shape[1] // 4, 8, 1024))
    from relightviewer.probe.convert import layout_size

    n = layout_size(image, layout)
    return int(np.clip(n if layout in ("cross-h", "cross-v", "strip") else n // 2, 8, 1024))


def probe_to_cube(image: np.ndarray, layout: str | None = None, size: int | None = None, *,
                  finite: str = "raise") -> np.ndarray:  # fmt: skip
    """Any probe as a float32 cube ``(6, N, N, 3)`` (face size ``size``, default
    :func:`default_cube_size`).  ``finite``: the NaN/inf policy of :mod:`relightviewer.validate`
    (``"allow"`` when the caller has checked the probe already)."""
    layout = guess_layout(image, layout)
    size = size or default_cube_size(image, layout)
    if layout == "cube" and np.asarray(image).shape[1] == size:
        from relightviewer.validate import check_cube

        cube = check_cube(image, finite=finite)
        if cube.shape != (6, size, size, 3):
            raise ShapeMismatchError(f"expected a (6, N, N, 3) cube map, got shape {cube.shape}")
        return np.ascontiguousarray(cube, dtype=np.float32)
    from relightviewer.probe.convert import convert_probe

    return np.ascontiguousarray(convert_probe(image, layout, "cube", size, finite=finite), dtype=np.float32)


def probe_to_latlong(image: np.ndarray, layout: str | None = None, *, finite: str = "raise") -> np.ndarray:
    """Any probe as a lat-long ``(H, 2H, 3) float32`` (unchanged when it is one); ``finite`` as
    in :func:`probe_to_cube`."""
    layout = guess_layout(image, layout)
    if layout == "latlong":
        from relightviewer.validate import check_probe

        return check_probe(image, "latlong", finite=finite)
    from relightviewer.probe.convert import convert_probe

    return convert_probe(image, layout, "latlong", finite=finite)


def probe_irradiance_sh(image: np.ndarray, layout: str | None = None, window=SH_WINDOW, *,
                        finite: str = "raise") -> np.ndarray:  # fmt: skip
    """SH coefficients of the irradiance E of a radiance probe, ``(9, 3) float32``.

    ``window`` is passed to :func:`relightviewer.diffuse.sh.sh_irradiance_coeffs` (``None`` for
    the plain truncated series, ``"dering"`` by default); ``finite`` as in :func:`probe_to_cube`.
    """
    from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_project

    coeffs = sh_project(probe_to_latlong(image, layout, finite=finite), order=2, finite="allow")
    return sh_irradiance_coeffs(coeffs, window).astype(np.float32)


def diffuse_map_sh(diffuse: np.ndarray, layout: str | None = None, *, finite: str = "raise") -> np.ndarray:
    """SH coefficients ``(9, 3) float32`` of a given diffuse (irradiance) probe: its plain
    projection (irradiance is band-limited to order 2 to within about 1 %)."""
    from relightviewer.diffuse.sh import sh_project

    return sh_project(probe_to_latlong(diffuse, layout, finite=finite), order=2, finite="allow").astype(np.float32)


def yaw_matrix(yaw_degrees: float) -> np.ndarray:
    """World → probe rotation ``(3, 3) float32`` for an environment turned by ``yaw`` about +Y.

    Turning the environment by +yaw (counter-clockwise seen from above) means a world direction
    looks up the probe at the direction turned by −yaw.
    """
    a = np.radians(-float(yaw_degrees))
    c, s = np.cos(a), np.sin(a)
    # rotation about +Y by angle a (right-handed): x' = c x + s z, z' = -s x + c z
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=np.float32)



def split_probe_sun(image: np.ndarray, layout: str | None = None, size: int | None = None, window=SH_WINDOW,
                    **sun_options):
    """Split the sun off a probe: ``(remainder_cube, remainder_sh, sun)``.

    The probe is taken to lat-long (unchanged when it is one), the sun detected and removed by
    :func:`relightviewer.diffuse.sun.split_sun` (``sun_options`` are its detection options),
    the sun-free remainder converted to a cube of face ``size`` (default
    :func:`default_cube_size`) and projected to SH irradiance with ``window``.

    Returns
    -------
    remainder_cube : (6, N, N, 3) float32 or None
    remainder_sh : (9, 3) float32 or None
    sun : SunInfo or None
        Direction in the probe's axes (the renderer turns it with the environment yaw).
        Without a sun all three are ``None``.
    """
    from relightviewer.diffuse.sun import split_sun

    layout = guess_layout(image, layout)
    latlong = probe_to_latlong(image, layout)
    rest, sun = split_sun(latlong, **sun_options)
    if sun is None:
        return None, None, None
    cube = probe_to_cube(rest, "latlong", size or default_cube_size(image, layout), finite="allow")
    sh = probe_irradiance_sh(rest, "latlong", window, finite="allow")
    return cube, sh, sun
