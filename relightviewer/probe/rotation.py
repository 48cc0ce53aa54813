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

from relightviewer.errors import InputError

__all__ = ["rotation_matrix", "parse_rotation", "rotation_angles"]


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
    """Parse ``"YAW,PITCH,ROLL"`` (degrees; missing trailing values are 0) for the CLI."""
    parts = [p.strip() for p in str(text).split(",")]
    if not 1 <= len(parts) <= 3:
        raise InputError(f"--rotate {text!r}: give YAW[,PITCH[,ROLL]] in degrees, e.g. --rotate 90,0,0")
    try:
        values = [float(p) for p in parts]
    except ValueError as exc:
        raise InputError(f"--rotate {text!r}: not a number ({exc}); give e.g. --rotate 90,0,0") from exc
    if not all(np.isfinite(values)):
        raise InputError(f"--rotate {text!r}: angles must be finite")
    values += [0.0] * (3 - len(values))
    return values[0], values[1], values[2]
