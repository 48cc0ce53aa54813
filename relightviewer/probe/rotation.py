"""Rotations of light probes: yaw / pitch / roll in degrees (right-handed, +Y up).

A probe rotated by ``R`` shows at direction ``d`` what the original showed at ``Rᵀ d``: a
feature seen along ``d₀`` moves to ``R d₀``.  ``R = R_y(yaw) · R_x(pitch) · R_z(roll)``: roll
about the view axis Z first, then pitch about X, then yaw about the vertical Y; every angle is
counter-clockwise when looking down its axis towards the origin.  So ``yaw = +90`` moves what was
straight ahead (−Z, the centre of a lat-long) to −X (a quarter of the width to the left), and
``pitch = +90`` lifts −Z to +Y (the zenith).
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import OptionError

__all__ = ["rotation_matrix", "parse_rotation", "rotation_angles", "rotate_directions"]


def rotation_matrix(yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """The ``(3, 3) float64`` matrix ``R_y(yaw) R_x(pitch) R_z(roll)``, angles in degrees."""
    y, p, r = np.radians([yaw, pitch, roll])
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    rz = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    return ry @ rx @ rz


def rotation_angles(matrix: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rotation_matrix`: ``(yaw, pitch, roll)`` in degrees (pitch in [−90, 90])."""
    m = np.asarray(matrix, dtype=np.float64)
    pitch = np.degrees(np.arcsin(np.clip(-m[1, 2], -1.0, 1.0)))
    yaw = np.degrees(np.arctan2(m[0, 2], m[2, 2]))
    roll = np.degrees(np.arctan2(m[1, 0], m[1, 1]))
    return float(yaw), float(pitch), float(roll)


def parse_rotation(text: str) -> tuple[float, float, float]:
    """Parse ``"YAW,PITCH,ROLL"`` (degrees; missing trailing values are 0).

    Errors are :class:`~relightviewer.errors.OptionError` about option ``rotation`` (a front end
    names it: ``--rotate`` on the command line).
    """
    parts = [p.strip() for p in str(text).split(",")]
    if not 1 <= len(parts) <= 3:
        raise OptionError(f"{{rotation}} {text!r}: give YAW[,PITCH[,ROLL]] in degrees, e.g. 90,0,0",
                          rotation="rotation")
    try:
        values = [float(p) for p in parts]
    except ValueError as exc:
        raise OptionError(f"{{rotation}} {text!r}: not a number ({exc}); give e.g. 90,0,0",
                          rotation="rotation") from exc
    if not all(np.isfinite(values)):
        raise OptionError(f"{{rotation}} {text!r}: angles must be finite", rotation="rotation")
    values += [0.0] * (3 - len(values))
    return values[0], values[1], values[2]


def rotate_directions(d: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``matrix @ d`` for every direction of ``d (..., 3)``, keeping ``d``'s float dtype.

    Written out per component: a ``(N, 3) @ (3, 3)`` matmul goes through BLAS, which is slow
    and erratic for this shape when its threads compete with other work.
    """
    d = np.asarray(d)
    if d.dtype not in (np.float32, np.float64):
        d = d.astype(np.float64)
    m = np.asarray(matrix, dtype=np.float64)
    t = d.dtype.type
    out = np.empty(d.shape, dtype=d.dtype)
    d0, d1, d2 = d[..., 0], d[..., 1], d[..., 2]
    for i in range(3):
        out[..., i] = t(m[i, 0]) * d0 + t(m[i, 1]) * d1 + t(m[i, 2]) * d2
    return out
