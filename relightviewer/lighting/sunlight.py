"""The split-off sun as a directional light, and the irradiance it and the remainder give together.

Units
-----
A sun of mean radiance ``L_sun`` (above the sky behind it) covering the solid angle ``Ω_sun``
is, seen from far away, a directional light whose irradiance at **normal incidence** is

    E_sun = L_sun · Ω_sun          (probe radiance units × sr, per RGB channel)

— :attr:`relightviewer.diffuse.sun.SunInfo.irradiance`.  A surface with unit normal ``n``
receives ``max(0, n·s) · E_sun`` from it (``s`` the unit vector towards the sun), and its
outgoing diffuse radiance is ``albedo / π`` times that, in the same units as the probe's
radiance — the same units as the SH irradiance ``E(n)`` of the remainder, so the two add:

    E_total(n) = E_remainder(n) + max(0, n·s) · E_sun        (unshadowed)

Replacing the sun's pixels by the sky around them and moving exactly the removed power into
``E_sun`` (:func:`relightviewer.diffuse.sun.split_sun`) makes this equal to the exact
irradiance of the full probe up to the sun's angular size.  Measured against full-resolution
exact summation over planes of every orientation (``tests/lighting/test_lighting_sunlight.py``
pins the tolerances):

* the split itself (exact remainder + sun) is within 0.02 % of the mean irradiance on every
  plane whose horizon is more than two sun radii ``ρ`` from the sun; on a plane containing the
  sun direction (grazing) a real disc is half below the horizon while a directional light is
  all-or-nothing, an error of about ``ρ/4 · E_sun`` (0.3–0.4 % of the mean on ``rooitou_park_1k``
  and the default scene's skies);
* the renderer's path (order-2 SH of the remainder + sun) is within 4.2 % on ``rooitou_park_1k``
  and 1.3–3.0 % on the default scene's skies, where order-2 SH of the full probe is 20–34 % off
  (``benchmarks/lighting.md``).
"""

from __future__ import annotations

import numpy as np

from relightviewer.diffuse.sh import sh_evaluate
from relightviewer.diffuse.sun import SunInfo
from relightviewer.errors import InputError, ShapeMismatchError

__all__ = ["sun_as_directional_light", "irradiance_with_sun"]


def sun_as_directional_light(sun: SunInfo | None) -> tuple[np.ndarray, np.ndarray]:
    """A sun as the renderer's directional light: ``(direction (3,), irradiance_rgb (3,))`` float32.

    Parameters
    ----------
    sun : SunInfo or None
        From :func:`relightviewer.diffuse.sun.split_sun` or :meth:`relightviewer.lighting.TimeOfDay.at`.

    Returns
    -------
    direction : (3,) float32
        Unit vector **towards** the sun, world axes (+Y up, default view along −Z).  The light
        travels along ``−direction`` (a shadow map looks along ``−direction``).
    irradiance_rgb : (3,) float32
        ``E_sun = L_sun · Ω_sun``: irradiance at normal incidence, probe radiance units × sr
        (module docstring).  A surface of normal ``n`` and albedo ``ρ`` reflects
        ``ρ / π · max(0, n·direction) · E_sun``.
        With ``sun=None`` (no sun): direction ``(0, 1, 0)`` and irradiance 0, so a shader can
        keep its uniforms bound.

    Examples
    --------
    >>> d, e = sun_as_directional_light(None)
    >>> d.tolist(), e.tolist()
    ([0.0, 1.0, 0.0], [0.0, 0.0, 0.0])
    """
    if sun is None:
        return np.array([0.0, 1.0, 0.0], np.float32), np.zeros(3, np.float32)
    if not isinstance(sun, SunInfo):
        raise InputError(f"a sun must be a SunInfo (relightviewer.diffuse.sun) or None, got {type(sun).__name__}")
    d = np.asarray(sun.direction, dtype=np.float64)
    norm = float(np.linalg.norm(d))
    if not np.isfinite(norm) or norm <= 0:
        raise InputError(f"the sun's direction is not a valid vector: {d.tolist()}")
    e = np.asarray(sun.irradiance, dtype=np.float64)  # = radiance · solid_angle by construction
    return (d / norm).astype(np.float32), e.astype(np.float32)


def irradiance_with_sun(irradiance_sh, sun: SunInfo | None, normals) -> np.ndarray:
    """Unshadowed irradiance of remainder SH plus sun at unit ``normals (..., 3)``: ``(..., 3)`` float64.

    ``max(0, Σ_k E_k Y_k(n)) + max(0, n·s) · E_sun`` — the numpy twin of what a shader computes
    from :attr:`LightingState.irradiance_sh <relightviewer.lighting.LightingState>` and
    :func:`sun_as_directional_light` (without shadows).
    """
    n = np.asarray(normals, dtype=np.float64)
    if n.shape[-1:] != (3,):
        raise ShapeMismatchError(f"normals must have shape (..., 3), not {n.shape}")
    e = np.maximum(sh_evaluate(np.asarray(irradiance_sh, dtype=np.float64), n), 0.0)
    if sun is not None:
        d, e_sun = sun_as_directional_light(sun)
        e = e + np.maximum(n @ d.astype(np.float64), 0.0)[..., None] * e_sun.astype(np.float64)
    return e
