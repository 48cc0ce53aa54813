"""Orbit camera (numpy only): azimuth/elevation/distance around a target point.

Conventions (shared/DESIGN.md): right-handed, +Y up; azimuth 0 and elevation 0 put the eye on
the +Z side of the target looking along −Z (the default view).  Azimuth grows counter-clockwise
seen from above (azimuth 90° puts the eye on +X, looking along −X); elevation is positive above
the target.  Matrices are row-major ``(4, 4) float32`` numpy arrays acting on column vectors
(``clip = P @ V @ p``); upload them to GLSL ``mat4`` uniforms as ``m.T.tobytes()`` (GL is
column-major) — :meth:`OrbitCamera.gl_bytes` does that.

Pixel coordinates for :meth:`OrbitCamera.ray` have their origin at the top-left corner of the
viewport, x to the right, y down, pixel centres at integer + 0.5 (like image arrays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["OrbitCamera", "look_at", "perspective"]


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """World → camera matrix ``(4, 4) float64`` looking from ``eye`` at ``target`` (camera looks along −Z)."""
    eye = np.asarray(eye, dtype=np.float64)
    f = np.asarray(target, dtype=np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(s) < 1e-12:  # looking straight up/down: pick any right vector
        s = np.cross(f, np.array([0.0, 0.0, -1.0]))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection ``(4, 4) float64`` (NDC z in [−1, 1])."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


@dataclass
class OrbitCamera:
    """A camera orbiting ``target`` at ``distance``.

    Attributes
    ----------
    azimuth, elevation : float
        Degrees; elevation is clamped to ±``max_elevation``.
    distance : float
        Eye–target distance (scene units, metres for the default scene), clamped to
        [``min_distance``, ``max_distance``].
    target : (3,) float64
        The point looked at and orbited around.
    fov_y : float
        Vertical field of view, degrees.
    orbit_speed : float
        Degrees per pixel of drag.
    zoom_factor : float
        Distance ratio per wheel step (wheel up = closer).
    """

    azimuth: float = 30.0
    elevation: float = 15.0
    distance: float = 30.0
    target: np.ndarray = field(default_factory=lambda: np.array([0.0, 3.0, 0.0]))
    fov_y: float = 50.0
    orbit_speed: float = 0.3
    zoom_factor: float = 0.9
    min_distance: float = 0.05
    max_distance: float = 1.0e4
    max_elevation: float = 89.0

    def __post_init__(self) -> None:
        self.target = np.asarray(self.target, dtype=np.float64).reshape(3).copy()
        self._clamp()
        self._home = (self.azimuth, self.elevation, self.distance, self.target.copy(), self.fov_y)

    # -- state -------------------------------------------------------------------------------
    def set_home(self) -> None:
        """Make the current pose the one :meth:`reset` returns to."""
        self._home = (self.azimuth, self.elevation, self.distance, self.target.copy(), self.fov_y)

    def reset(self) -> None:
        """Back to the home pose (the pose at construction, :meth:`set_home` or :meth:`frame`)."""
        az, el, dist, target, fov = self._home
        self.azimuth, self.elevation, self.distance, self.target, self.fov_y = az, el, dist, target.copy(), fov

    def frame(self, bounds_min, bounds_max, azimuth: float | None = None, elevation: float | None = None) -> None:
        """Aim at the centre of an axis-aligned box and back off until it fits the view; sets home."""
        lo, hi = np.asarray(bounds_min, dtype=np.float64), np.asarray(bounds_max, dtype=np.float64)
        self.target = (lo + hi) / 2.0
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
        self.distance = radius / math.sin(math.radians(self.fov_y) / 2.0) * 1.1
        if azimuth is not None:
            self.azimuth = float(azimuth)
        if elevation is not None:
            self.elevation = float(elevation)
        self.max_distance = max(self.max_distance, self.distance * 20.0)
        self.min_distance = min(self.min_distance, radius * 0.01)
        self._clamp()
        self.set_home()

    def _clamp(self) -> None:
        self.elevation = float(np.clip(self.elevation, -self.max_elevation, self.max_elevation))
        self.distance = float(np.clip(self.distance, self.min_distance, self.max_distance))
        self.azimuth = float((self.azimuth + 180.0) % 360.0 - 180.0)

    # -- interaction -------------------------------------------------------------------------
    def orbit(self, dx_pixels: float, dy_pixels: float) -> None:
        """Drag by ``(dx, dy)`` pixels: right drag turns the view to the right-hand side of the
        model (azimuth decreases), down drag raises the eye (elevation increases)."""
        self.azimuth -= dx_pixels * self.orbit_speed
        self.elevation += dy_pixels * self.orbit_speed
        self._clamp()

    def zoom(self, wheel_steps: float) -> None:
        """Wheel steps: positive moves closer (distance × ``zoom_factor`` per step)."""
        self.distance *= self.zoom_factor ** float(wheel_steps)
        self._clamp()

    def pan(self, dx_pixels: float, dy_pixels: float, viewport_height: int = 720) -> None:
        """Move the target in the view plane so the scene follows the cursor (grab-and-drag)."""
        right, up, _ = self.basis()
        scale = 2.0 * self.distance * math.tan(math.radians(self.fov_y) / 2.0) / max(viewport_height, 1)
        self.target = self.target + (-dx_pixels * right + dy_pixels * up) * scale

    # -- geometry ----------------------------------------------------------------------------
    def eye(self) -> np.ndarray:
        """Eye position ``(3,) float64``."""
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        offset = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
        return self.target + self.distance * offset

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World-space ``(right, up, forward)`` unit vectors of the camera."""
        v = look_at(self.eye(), self.target)
        return v[0, :3].copy(), v[1, :3].copy(), -v[2, :3].copy()

    def near_far(self) -> tuple[float, float]:
        """Clip planes scaled with the distance (depth precision stays usable at any zoom)."""
        return self.distance * 1e-3, self.distance * 1e3

    def view_matrix(self) -> np.ndarray:
        """World → camera, ``(4, 4) float32``."""
        return look_at(self.eye(), self.target).astype(np.float32)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """Camera → clip, ``(4, 4) float32``; ``aspect`` = width / height."""
        near, far = self.near_far()
        return perspective(self.fov_y, aspect, near, far).astype(np.float32)

    def view_projection(self, aspect: float) -> np.ndarray:
        """``P @ V``, ``(4, 4) float32``."""
        near, far = self.near_far()
        m = perspective(self.fov_y, aspect, near, far) @ look_at(self.eye(), self.target)
        return m.astype(np.float32)

    @staticmethod
    def gl_bytes(matrix: np.ndarray) -> bytes:
        """Bytes for a GLSL ``mat4`` uniform (column-major)."""
        return np.ascontiguousarray(np.asarray(matrix, dtype=np.float32).T).tobytes()

    def ray(self, x: float, y: float, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """World-space ray through pixel position ``(x, y)`` of a ``width``×``height`` viewport.

        Returns ``(origin (3,), direction (3,))`` float64, direction a unit vector.  ``x, y`` are
        continuous pixel coordinates from the top-left corner (pixel ``(i, j)``'s centre is
        ``(i + 0.5, j + 0.5)``).
        """
        d = self.rays(np.array([x], dtype=np.float64), np.array([y], dtype=np.float64), width, height)
        return self.eye(), d[0]

    def rays(self, x: np.ndarray, y: np.ndarray, width: int, height: int) -> np.ndarray:
        """Unit world-space view directions for arrays of pixel positions, ``(..., 3) float64``."""
        right, up, forward = self.basis()
        t = math.tan(math.radians(self.fov_y) / 2.0)
        aspect = width / height
        a = (2.0 * np.asarray(x, dtype=np.float64) / width - 1.0) * t * aspect
        b = (1.0 - 2.0 * np.asarray(y, dtype=np.float64) / height) * t
        d = forward + a[..., None] * right + b[..., None] * up
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def pixel_directions(self, width: int, height: int) -> np.ndarray:
        """View direction of every pixel centre, ``(H, W, 3) float64`` (row 0 = top)."""
        ys, xs = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
        return self.rays(xs, ys, width, height)
