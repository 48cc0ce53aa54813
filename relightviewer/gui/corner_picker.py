"""Picking a wall's four corners in a photo for the rectification (issue 6), GL-free.

The *Rectify wall photo* window shows a photo (or the computed reflectance map) and lets the
user click the wall's corners in the order :data:`relightviewer.intrinsic.CORNER_ORDER`
(top-left, top-right, bottom-right, bottom-left), drag a corner to adjust it, zoom with the
wheel about the pointer and pan with the right or middle button.  :class:`CornerPicker` holds
all of that as plain numbers, so the mapping and the editing are tested without a window; the
panel (:func:`relightviewer.gui.panels.draw_rectify_window`) only feeds it the pointer and
draws what it says.

Coordinates
-----------
*Image* coordinates are those of :mod:`relightviewer.intrinsic.rectify` (and of
``relightviewer reflectance --rectify``): continuous pixels of the full-resolution image, origin
at the top-left corner of the top-left pixel, x right, y down.  *Screen* coordinates are ImGui's
window pixels.  With the canvas's top-left corner at ``origin`` (screen), the image is drawn at
``origin + pan`` with ``zoom`` screen pixels per image pixel::

    screen = origin + pan + zoom * image          image = (screen - origin - pan) / zoom

The preview texture may be smaller than the image (it is downsampled for the GPU); it covers
the same rectangle, so the mapping does not depend on it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError

__all__ = ["CornerPicker", "preview_rgba8", "PREVIEW_MAX", "ZOOM_RANGE", "GRAB_RADIUS"]

#: the longest side of the preview texture (the GPU copy of the image shown)
PREVIEW_MAX = 2048
#: zoom limits, screen pixels per image pixel
ZOOM_RANGE = (1.0 / 64.0, 32.0)
#: a press this close to a corner (screen pixels) grabs it instead of placing a new one
GRAB_RADIUS = 10.0


def preview_rgba8(image: np.ndarray, hdr: bool, max_size: int = PREVIEW_MAX) -> np.ndarray:
    """An 8-bit RGBA preview of ``image`` for the GPU: box-downsampled to at most ``max_size``
    on its longer side; HDR (linear) values are scaled so the 99th percentile of the luminance
    shows as white and sRGB-like encoded with gamma 2.2, LDR values (already encoded, 0..1) are
    shown as they are.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) float
    hdr : bool

    Returns
    -------
    (h, w, 4) uint8, top row first
    """
    img = np.asarray(image, np.float32)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] < 3:
        raise InputError(f"the image to rectify must be (H, W, 3), got shape {np.shape(image)}")
    img = img[..., :3]
    factor = int(np.ceil(max(img.shape[:2]) / float(max_size)))
    if factor > 1:  # box filter: crop to a multiple of the factor, average the blocks
        h, w = (img.shape[0] // factor) * factor, (img.shape[1] // factor) * factor
        img = img[:h, :w].reshape(h // factor, factor, w // factor, factor, 3).mean(axis=(1, 3), dtype=np.float64)
        img = img.astype(np.float32)
    img = np.where(np.isfinite(img), img, 0.0)
    if hdr:
        lum = img @ np.array([0.2126, 0.7152, 0.0722], np.float32)
        white = float(np.percentile(lum, 99.0)) if lum.size else 1.0
        img = np.clip(img / (white if white > 0 else 1.0), 0.0, 1.0) ** (1.0 / 2.2)
    rgb = np.clip(np.round(255.0 * np.clip(img, 0.0, 1.0)), 0, 255).astype(np.uint8)
    return np.concatenate([rgb, np.full(rgb.shape[:2] + (1,), 255, np.uint8)], axis=2)


@dataclass
class CornerPicker:
    """Corners of a wall in an image, and the view of that image in the picker's canvas.

    Parameters
    ----------
    image : (H, W, 3) float32
        The image to rectify (full resolution; the rectification samples it).
    name : str
        What it is (a file name, "reflectance map"), shown in the window's title line.
    hdr : bool
        Linear values (shown scaled to the 99th percentile) rather than LDR codes / 255.
    encoding : {"srgb", "none"}
        LDR images only: how the codes / 255 are made linear for the texture (``srgb``: decoded
        as :func:`relightviewer.scene.load_texture` does for PNG/JPEG textures; ``none``: used
        as they are).  HDR images are linear already.
    source : Path, optional
        The file it came from (a save never overwrites it).
    """

    image: np.ndarray
    name: str = "image"
    hdr: bool = True
    source: Path | None = None
    encoding: str = "srgb"
    #: up to four (x, y) image points, in :data:`~relightviewer.intrinsic.CORNER_ORDER`
    corners: list[tuple[float, float]] = field(default_factory=list)
    zoom: float = 1.0
    pan: tuple[float, float] = (0.0, 0.0)
    #: screen position of the canvas's top-left corner (set by the panel every frame)
    origin: tuple[float, float] = (0.0, 0.0)
    #: canvas size in screen pixels (set by the panel)
    canvas: tuple[float, float] = (640.0, 480.0)
    #: index of the corner being dragged, or None
    dragging: int | None = None
    #: texture size of the result; None = :func:`~relightviewer.intrinsic.rectify.default_size`
    size: tuple[int, int] | None = None
    #: the wall-texture slot the result replaces ("none": only save it) and the file to save to
    load_as: str = "reflectance"
    save_path: str = ""
    #: fit the view to the canvas on the next frame (the canvas size is known only then)
    needs_fit: bool = True
    #: the GL texture name of the preview (set by the window; 0 = not uploaded yet)
    texture_id: int = 0
    #: the 8-bit preview to upload, (h, w, 4) uint8 (:meth:`make_preview`, in a worker: a
    #: 24-megapixel photo takes ~0.7 s, too long for the frame loop)
    preview: np.ndarray | None = None

    def __post_init__(self) -> None:
        img = np.asarray(self.image, np.float32)
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        if img.ndim != 3 or img.shape[2] < 3 or img.shape[0] < 2 or img.shape[1] < 2:
            raise InputError(f"{self.name}: the image to rectify must be (H, W, 3) of at least 2x2, "
                             f"got shape {np.shape(self.image)}")  # fmt: skip
        self.image = img[..., :3]

    def linear_image(self) -> np.ndarray:
        """The image the rectification warps: linear values (LDR codes decoded per :attr:`encoding`)."""
        if self.hdr or self.encoding == "none":
            return self.image
        if self.encoding != "srgb":
            raise InputError(f"{self.name}: photo encoding must be srgb or none, got {self.encoding!r}")
        from relightviewer.intrinsic.linearize import srgb_to_linear

        return np.asarray(srgb_to_linear(np.clip(self.image, 0.0, 1.0)), np.float32)

    def make_preview(self, max_size: int = PREVIEW_MAX) -> np.ndarray:
        """Compute (and keep) :attr:`preview` with :func:`preview_rgba8`."""
        self.preview = preview_rgba8(self.image, self.hdr, max_size)
        return self.preview

    # -- the view ------------------------------------------------------------------------------
    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    @property
    def height(self) -> int:
        return int(self.image.shape[0])

    def image_to_screen(self, x, y) -> tuple:
        """Screen position of image point(s) ``(x, y)`` (scalars or arrays)."""
        return (self.origin[0] + self.pan[0] + self.zoom * np.asarray(x, np.float64),
                self.origin[1] + self.pan[1] + self.zoom * np.asarray(y, np.float64))  # fmt: skip

    def screen_to_image(self, sx, sy) -> tuple:
        """Image point under screen position(s) ``(sx, sy)`` (inverse of :meth:`image_to_screen`)."""
        return ((np.asarray(sx, np.float64) - self.origin[0] - self.pan[0]) / self.zoom,
                (np.asarray(sy, np.float64) - self.origin[1] - self.pan[1]) / self.zoom)  # fmt: skip

    def set_canvas(self, origin: tuple[float, float], size: tuple[float, float]) -> None:
        """Where the panel draws the canvas this frame (screen pixels)."""
        self.origin = (float(origin[0]), float(origin[1]))
        self.canvas = (max(float(size[0]), 1.0), max(float(size[1]), 1.0))

    def fit(self) -> None:
        """Zoom and pan so the whole image is shown, centred in the canvas."""
        cw, ch = self.canvas
        self.zoom = float(np.clip(min(cw / self.width, ch / self.height), *ZOOM_RANGE))
        self.pan = ((cw - self.zoom * self.width) / 2.0, (ch - self.zoom * self.height) / 2.0)

    def zoom_at(self, sx: float, sy: float, factor: float) -> None:
        """Zoom by ``factor`` keeping the image point under screen ``(sx, sy)`` where it is."""
        if not (np.isfinite(factor) and factor > 0):
            raise InputError(f"zoom factor must be positive, got {factor!r}")
        x, y = self.screen_to_image(sx, sy)
        self.zoom = float(np.clip(self.zoom * factor, *ZOOM_RANGE))
        self.pan = (float(sx - self.origin[0] - self.zoom * x), float(sy - self.origin[1] - self.zoom * y))

    def pan_by(self, dx: float, dy: float) -> None:
        self.pan = (self.pan[0] + float(dx), self.pan[1] + float(dy))

    # -- the corners ---------------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        return len(self.corners) == 4

    def next_corner(self) -> str | None:
        """The name of the corner the next click places, or None when all four are placed."""
        from relightviewer.intrinsic.rectify import CORNER_ORDER

        return None if self.complete else CORNER_ORDER[len(self.corners)]

    def _clamped(self, x: float, y: float) -> tuple[float, float]:
        return (float(np.clip(x, 0.0, self.width)), float(np.clip(y, 0.0, self.height)))

    def corner_near(self, sx: float, sy: float, radius: float = GRAB_RADIUS) -> int | None:
        """Index of the placed corner nearest to screen ``(sx, sy)`` within ``radius``, or None."""
        if not self.corners:
            return None
        pts = np.asarray(self.corners, np.float64)
        px, py = self.image_to_screen(pts[:, 0], pts[:, 1])
        d = np.hypot(px - sx, py - sy)
        i = int(np.argmin(d))
        return i if d[i] <= radius else None

    def press(self, sx: float, sy: float) -> int | None:
        """A left press at screen ``(sx, sy)``: grab the corner there (to drag it), or place the
        next corner (clamped to the image); returns the corner's index (None: nothing happened,
        all four are placed and none is near)."""
        near = self.corner_near(sx, sy)
        if near is not None:
            self.dragging = near
            return near
        if self.complete:
            return None
        self.corners.append(self._clamped(*self.screen_to_image(sx, sy)))
        self.dragging = len(self.corners) - 1  # keep the button down to adjust it at once
        return self.dragging

    def drag_to(self, sx: float, sy: float) -> None:
        """Move the grabbed corner to screen ``(sx, sy)`` (nothing when none is grabbed)."""
        if self.dragging is not None:
            self.corners[self.dragging] = self._clamped(*self.screen_to_image(sx, sy))

    def release(self) -> None:
        self.dragging = None

    def undo(self) -> None:
        """Remove the last corner placed."""
        if self.corners:
            self.corners.pop()
        self.dragging = None

    def reset(self) -> None:
        """Remove every corner."""
        self.corners.clear()
        self.dragging = None

    def set_corners(self, corners) -> None:
        """Set all four corners from 8 numbers / a (4, 2) array / ``"X1,Y1,...,X4,Y4"``."""
        from relightviewer.intrinsic.rectify import parse_corners

        pts = parse_corners(corners) if isinstance(corners, str) else np.asarray(corners, np.float64).reshape(-1, 2)
        if pts.shape != (4, 2) or not np.isfinite(pts).all():
            raise InputError(f"{self.name}: give 4 corners (8 numbers), got {np.asarray(corners).tolist()}")
        self.corners = [self._clamped(x, y) for x, y in pts]
        self.dragging = None

    def corners_array(self) -> np.ndarray:
        """``(4, 2)`` float64 in :data:`~relightviewer.intrinsic.CORNER_ORDER`; raises when not all placed."""
        if not self.complete:
            raise InputError(f"{self.name}: place all four corners first (next: {self.next_corner()})")
        return np.asarray(self.corners, np.float64)

    def corners_text(self) -> str:
        """The corners as ``relightviewer reflectance --rectify`` takes them (empty until all four)."""
        if not self.complete:
            return ""
        return ",".join(f"{v:.1f}".rstrip("0").rstrip(".") for xy in self.corners for v in xy)

    def problem(self) -> str | None:
        """Why the corners cannot be rectified (None when they can): fewer than four, or not a
        convex quadrilateral clockwise in the image (top-left, top-right, bottom-right, bottom-left)."""
        from relightviewer.intrinsic.rectify import CORNER_ORDER

        if not self.complete:
            return f"click the {self.next_corner()} corner ({len(self.corners)} of 4 placed)"
        p = np.asarray(self.corners, np.float64)
        e = np.roll(p, -1, axis=0) - p
        cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
        scale = max(np.ptp(p[:, 0]), np.ptp(p[:, 1]), 1e-9) ** 2
        if np.all(cross > 1e-6 * scale):
            return None
        if np.all(cross < -1e-6 * scale):
            return f"the corners go anticlockwise: place them {', '.join(CORNER_ORDER)}"
        return f"the corners do not form a convex quadrilateral in the order {', '.join(CORNER_ORDER)}"

    def output_size(self) -> tuple[int, int]:
        """The texture size asked for, or the quadrilateral's mean edge lengths."""
        from relightviewer.intrinsic.rectify import default_size

        if self.size is not None:
            return self.size
        return default_size(self.corners_array())

    def set_size(self, width: int | None, height: int | None = None) -> None:
        """The result's size in texels; ``None`` goes back to the automatic size."""
        if width is None:
            self.size = None
            return
        w, h = int(width), int(height if height is not None else width)
        if w < 1 or h < 1 or w * h > 1 << 26:
            raise InputError(f"the texture size must be at least 1x1 and at most 2^26 texels, got {w}x{h}")
        self.size = (w, h)
