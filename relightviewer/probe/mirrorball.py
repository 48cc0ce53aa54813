"""Light probes from photographs of a mirror (chrome) ball: one view, or two views 90° apart.

A ball image is the ``mirrorball`` layout (shared/DESIGN.md): the ball seen orthographically
from +Z, its centre reflecting +Z (the camera) and its rim reflecting −Z.  The solid angle per
unit image area is constant (4 per unit disk area), but the mapping's radial stretch
``dα/dr = 2/√(1 − r²)`` grows without bound towards the rim: everything in a cone around −Z —
the region *behind the ball* — is squeezed into a thin ring at the rim, where the ball's edge,
its Fresnel rise and any mis-cropping smear it.  That cone is the **blind spot**.  The centre
shows the camera and photographer (the **camera reflection**).

- :func:`mirrorball_probe` (one view): converts to a lat-long and returns a mask and weight of
  how well every direction is sampled, reporting the blind spot's size; masked directions keep
  their poor estimate or are blacked out.
- :func:`combine_mirrorballs` (two views ``angle`` apart about the vertical axis, 90° ideal):
  each view's blind spot and camera reflection fall where the other view samples well; the
  views are equalised (median log ratio where both are good) and blended with smooth quality
  weights.

References
----------
P. Debevec, "Rendering synthetic objects into real scenes", SIGGRAPH 1998, §3 (two mirror-ball
views 90° apart to remove the camera and fill the blind spot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from relightviewer.errors import InputError, OptionError
from relightviewer.probe import layouts as L
from relightviewer.probe.convert import convert_probe
from relightviewer.probe.rotation import rotation_matrix
from relightviewer.progress import ProgressFn, report
from relightviewer.validate import check_image, check_probe

__all__ = [
    "MirrorBallReport",
    "ball_quality",
    "crop_ball",
    "mirrorball_probe",
    "combine_mirrorballs",
    "DEFAULT_BLIND_DEG",
    "DEFAULT_CAMERA_DEG",
]

#: Half-angle of the blind cone around the direction behind the ball (degrees): at 30° the
#: radial stretch is 4× the centre's (r = sin 75° ≈ 0.966).
DEFAULT_BLIND_DEG = 30.0
#: Half-angle of the cone around the camera direction hidden by the camera's reflection.
DEFAULT_CAMERA_DEG = 10.0


@dataclass
class MirrorBallReport:
    """What a mirror-ball conversion measured.

    blind_deg, camera_deg : the cones' half-angles used (degrees)
    blind_fraction : fraction of the sphere in the output that no view samples well
    gains : per-view per-channel gains applied (two views), else ((1, 1, 1),)
    views : number of views
    """

    blind_deg: float
    camera_deg: float
    blind_fraction: float
    gains: tuple = ((1.0, 1.0, 1.0),)
    views: int = 1

    def summary(self) -> str:
        sr = self.blind_fraction * 4 * math.pi
        return (
            f"{self.views} view(s); poorly sampled: {100 * self.blind_fraction:.2f}% of the sphere ({sr:.3f} sr; "
            f"blind cone {self.blind_deg:g}° behind the ball"
            + (f", camera cone {self.camera_deg:g}°" if self.camera_deg > 0 else "")
            + ")"
            + (f"; view gains {[tuple(round(g, 3) for g in v) for v in self.gains]}" if self.views > 1 else "")
        )


def _smooth01(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def ball_quality(
    d: np.ndarray, camera_dir=(0.0, 0.0, 1.0), blind_deg: float = DEFAULT_BLIND_DEG, camera_deg: float = 0.0
) -> np.ndarray:
    """Sampling-quality weight in [0, 1] of world directions ``d (..., 3)`` for a ball view whose
    camera sits along ``camera_dir``.

    0 inside the blind cone (half-angle ``blind_deg`` around ``−camera_dir``) and inside the
    camera cone (``camera_deg`` around ``camera_dir``); rises smoothly to 1 over the next
    ``max(10°, half the cone)``.
    """
    c = np.asarray(camera_dir, dtype=np.float64)
    c = c / np.linalg.norm(c)
    d = np.asarray(d, dtype=np.float64)
    cosang = (d[..., 0] * c[0] + d[..., 1] * c[1] + d[..., 2] * c[2]) / np.maximum(np.linalg.norm(d, axis=-1), 1e-300)
    ang_from_back = np.degrees(np.arccos(np.clip(-cosang, -1.0, 1.0)))
    ang_from_cam = 180.0 - ang_from_back
    fb = max(10.0, blind_deg / 2)
    w = _smooth01((ang_from_back - blind_deg) / fb) if blind_deg > 0 else np.ones(d.shape[:-1])
    if camera_deg > 0:
        fc = max(10.0, camera_deg / 2)
        w = w * _smooth01((ang_from_cam - camera_deg) / fc)
    return w


def crop_ball(image, cx: float, cy: float, radius: float, size: int | None = None) -> np.ndarray:
    """Resample the ball of centre ``(cx, cy)`` and ``radius`` (pixel-index coordinates) of a
    photo into an ``N × N`` mirror-ball image whose inscribed disk is the ball (bilinear)."""
    from scipy.ndimage import map_coordinates

    a = check_image(image, "ball photo")
    h, w = a.shape[:2]
    if not all(math.isfinite(float(v)) for v in (cx, cy, radius)) or radius <= 0:
        raise OptionError(f"{{circle}} {cx:g},{cy:g},{radius:g}: give a finite centre and a positive radius",
                          circle="ball circle")
    slack = 0.05 * radius + 1.0  # a fitted circle may overhang the crop a little
    if cx - radius < -slack or cy - radius < -slack or cx + radius > w - 1 + slack or cy + radius > h - 1 + slack:
        raise OptionError(f"{{circle}} {cx:g},{cy:g},{radius:g}: the ball circle must lie inside the {w}x{h} photo",
                          circle="ball circle")
    n = int(size) if size is not None else max(2, int(round(2 * radius)))
    c = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    xs = cx + c[None, :] * radius
    ys = cy + c[:, None] * radius
    xs, ys = np.broadcast_arrays(xs, ys)
    out = np.stack([map_coordinates(a[..., k], [ys, xs], order=1, mode="nearest") for k in range(3)], axis=-1)
    return out.astype(np.float32)


def _check_cones(blind_deg, camera_deg) -> None:
    """The blind and camera cones' half-angles: finite degrees in [0, 90] (OptionError naming them)."""
    for key, value, what in (("blind", blind_deg, "blind-cone half-angle"),
                             ("camera", camera_deg, "camera-cone half-angle")):
        ok = isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(float(value))
        if not ok or not 0.0 <= float(value) <= 90.0:
            raise OptionError(f"{{{key}}} {value}: must be degrees in [0, 90] (a cone's half-angle)", **{key: what})


def _check_ball(ball, name: str) -> np.ndarray:
    """A square ``(N, N, 3)`` mirror-ball crop as float32, checked once (:func:`relightviewer.validate.check_probe`)."""
    return check_probe(ball, "mirrorball", name)


def mirrorball_probe(
    ball,
    height: int | None = None,
    *,
    blind_deg: float = DEFAULT_BLIND_DEG,
    camera_deg: float = 0.0,
    fill: str = "keep",
    rotation=None,
    progress: ProgressFn | None = None,
) -> tuple[np.ndarray, np.ndarray, MirrorBallReport]:
    """One mirror-ball view → lat-long probe, with its blind spot measured and masked.

    Parameters
    ----------
    ball : (N, N, 3)
        The ball cropped to its inscribed disk (:func:`crop_ball`).
    height : int, optional
        Output lat-long height; default N/2 (the ball's resolution at its centre).
    blind_deg, camera_deg : float
        Half-angles of the poorly sampled cone behind the ball and of the camera's reflection.
    fill : {"keep", "black"}
        Keep the (smeared) estimate in the masked directions or set them to 0.
    rotation : (yaw, pitch, roll), optional
        Rotation of the result (:mod:`relightviewer.probe.rotation`).

    Returns
    -------
    latlong : (H, 2H, 3) float32
    weight : (H, 2H) float32
        Sampling quality in [0, 1]; ``weight == 0`` is the masked region.
    report : MirrorBallReport
    """
    if fill not in ("keep", "black"):
        raise InputError(f"fill must be 'keep' or 'black', not {fill!r}")
    _check_cones(blind_deg, camera_deg)
    a = _check_ball(ball, "mirror ball")
    h = max(1, a.shape[0] // 2) if height is None else int(height)
    ll = convert_probe(a, "mirrorball", "latlong", size=h, rotation=rotation, progress=progress, finite="allow")
    cam = np.array([0.0, 0.0, 1.0])
    if rotation is not None:
        cam = rotation_matrix(*rotation) @ cam
    w = ball_quality(L.latlong_directions(h), cam, blind_deg, camera_deg).astype(np.float32)
    omega = L.latlong_solid_angles(h)
    frac = float(omega[w <= 0].sum() / (4 * np.pi))
    if fill == "black":
        ll[w <= 0] = 0.0
    return ll, w, MirrorBallReport(blind_deg, camera_deg, frac)


def combine_mirrorballs(
    ball_a,
    ball_b,
    angle: float = 90.0,
    height: int | None = None,
    *,
    blind_deg: float = DEFAULT_BLIND_DEG,
    camera_deg: float = DEFAULT_CAMERA_DEG,
    equalise: bool = True,
    progress: ProgressFn | None = None,
) -> tuple[np.ndarray, np.ndarray, MirrorBallReport]:
    """Two mirror-ball views → one probe without the camera and without the blind spot.

    Parameters
    ----------
    ball_a, ball_b : (N, N, 3)
        Crops of the same ball; view A defines the frame (its camera at +Z).
    angle : float
        Where camera B stood: ``angle`` degrees about the vertical axis from camera A, positive
        to camera A's right (+X); 90 is the classic choice (Debevec 1998).
    height : int, optional
        Output lat-long height; default N/2.
    blind_deg, camera_deg : float
        Cones excluded from each view (see :func:`ball_quality`).
    equalise : bool
        Scale view B per channel to view A by the median ratio where both views are good
        (exposure / white-balance changes between the shots).

    Returns
    -------
    latlong : (H, 2H, 3) float32
    weight : (H, 2H) float32
        Summed quality of the two views; 0 where neither samples well.
    report : MirrorBallReport
    """
    _check_cones(blind_deg, camera_deg)
    a = _check_ball(ball_a, "first mirror ball")
    b = _check_ball(ball_b, "second mirror ball")
    if not np.isfinite(angle) or abs(angle) < 20 or abs(angle) > 160:
        raise OptionError(
            f"{{angle}} {angle:g}: views that far apart cannot fill each other's blind spot well; use two views "
            "60–120° apart (90° best)", angle="angle between the views"
        )
    h = max(1, min(a.shape[0], b.shape[0]) // 2) if height is None else int(height)
    report(progress, 0.0, "converting first view")
    la = convert_probe(a, "mirrorball", "latlong", size=h, finite="allow")
    report(progress, 0.4, "converting second view")
    lb = convert_probe(b, "mirrorball", "latlong", size=h, rotation=(angle, 0.0, 0.0), finite="allow")
    d = L.latlong_directions(h)
    cam_a = np.array([0.0, 0.0, 1.0])
    cam_b = rotation_matrix(angle, 0.0, 0.0) @ cam_a
    wa = ball_quality(d, cam_a, blind_deg, camera_deg)
    wb = ball_quality(d, cam_b, blind_deg, camera_deg)
    gains_b = np.ones(3)
    if equalise:
        both = (wa > 0.99) & (wb > 0.99) & (la.min(axis=-1) > 0) & (lb.min(axis=-1) > 0)
        if both.sum() >= 16:
            gains_b = np.exp(np.median(np.log(la[both]) - np.log(lb[both]), axis=0))
    lb = lb * gains_b.astype(np.float32)
    wsum = wa + wb
    out = np.where(
        wsum[..., None] > 0,
        (la * wa[..., None] + lb * wb[..., None]) / np.maximum(wsum, 1e-12)[..., None],
        0.5 * (la + lb),
    ).astype(np.float32)
    omega = L.latlong_solid_angles(h)
    frac = float(omega[wsum <= 0].sum() / (4 * np.pi))
    report(progress, 1.0, "combined")
    rep = MirrorBallReport(blind_deg, camera_deg, frac, ((1.0, 1.0, 1.0), tuple(float(g) for g in gains_b)), 2)
    return out, wsum.astype(np.float32), rep
