"""Loading a photo sequence for reflectance estimation: files → linear images + validity mask.

Shared by ``relightviewer reflectance`` and the viewer's Tools menu, so both treat LDR codes,
HDR files, masks and clipped samples the same way:

* LDR files (PNG/JPEG/TIFF, 8 or 16 bit): samples whose *code* is below ``min_code`` (default 1:
  code 0, the log of zero) or above ``max_code`` (default: the top code minus 1, i.e. clipped)
  are excluded per channel; the codes are then linearised (:mod:`.linearize`);
* HDR files (.hdr, .exr): used as they are; zeros are excluded by the estimator, values at or
  above ``max_value`` (if given) too;
* a mask image (white = use, black = ignore; ``invert_mask`` swaps that) is combined with the
  per-sample validity.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.progress import ProgressFn, report

__all__ = ["IMAGE_SUFFIXES", "ImageSequence", "collect_inputs", "load_mask", "load_sequence"]

IMAGE_SUFFIXES = (".hdr", ".pic", ".rgbe", ".exr", ".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")


@dataclass
class ImageSequence:
    """A loaded sequence.

    paths : list of Path, in order
    images : list of (H, W, 3) float32, linear
    mask : None, (H, W) or (N, H, W, 3) bool, True where a sample may be used
    kind : "ldr" or "hdr"
    saturation : float or None, the estimator's ``saturation`` (HDR ``max_value``)
    """

    paths: list
    images: list
    mask: np.ndarray | None
    kind: str
    saturation: float | None = None


def collect_inputs(items) -> list[Path]:
    """Expand folders (their image files, sorted by name) and keep files in the given order."""
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES)
            if not found:
                raise InputError(f"{p}: the folder holds no image files ({', '.join(IMAGE_SUFFIXES)})")
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise InputError(f"{p}: no such file or folder")
    return out


def load_mask(path, shape: tuple[int, int], invert: bool = False) -> np.ndarray:
    """A mask image as ``(H, W)`` bool: True where the mean of its channels is above 0.5 (white)."""
    from relightviewer.imageio import read_image

    m = read_image(path)
    if m.shape[:2] != tuple(shape):
        raise ShapeMismatchError(f"{path}: the mask is {m.shape[1]}x{m.shape[0]}, the photos are {shape[1]}x{shape[0]}")
    use = m.mean(axis=2) > 0.5
    if invert:
        use = ~use
    if not use.any():
        raise InputError(f"{path}: the mask excludes every pixel (white = use; see invert)")
    return use


def load_sequence(
    paths,
    *,
    linearize="none",
    mask=None,
    invert_mask: bool = False,
    min_code: int = 1,
    max_code: int | None = None,
    max_value: float | None = None,
    progress: ProgressFn | None = None,
) -> ImageSequence:
    """Read photos of one view for :func:`relightviewer.intrinsic.estimate_reflectance`.

    Parameters
    ----------
    paths : sequence of paths (folders are expanded, see :func:`collect_inputs`)
    linearize : str, number or Linearizer
        For LDR files: ``"none"``, ``"srgb"``, ``"gamma:G"`` or a response-curve CSV path.
    mask : path or (H, W) bool array, optional
        Pixels to use (white / True).
    invert_mask : bool
        The mask marks the pixels to ignore instead.
    min_code, max_code : int
        LDR: usable codes (default 1 .. top − 1).
    max_value : float, optional
        HDR: values at or above it are excluded.
    progress : callable, optional

    Returns
    -------
    ImageSequence

    Raises
    ------
    InputError, ShapeMismatchError, FormatError
        Missing files, fewer than 2 images, LDR mixed with HDR, different sizes, bad options.
    """
    from relightviewer.imageio import read_image_info
    from relightviewer.intrinsic.linearize import Linearizer, parse_linearize

    files = collect_inputs(paths)
    if len(files) < 2:
        raise InputError(f"need at least 2 photos of the same view, got {len(files)}")
    lin = linearize if isinstance(linearize, Linearizer) else parse_linearize(linearize)
    images: list = []
    sample_mask = None
    kind = None
    shape = None
    for i, p in enumerate(files):
        report(progress, i / len(files), f"reading {p.name}")
        img, info = read_image_info(p)
        fmt = "ldr" if info["format"] == "ldr" else "hdr"
        if kind is None:
            kind, shape = fmt, img.shape
        elif fmt != kind:
            raise InputError(f"{p}: is {fmt.upper()} but {files[0]} is {kind.upper()}; do not mix LDR and HDR")
        elif img.shape != shape:
            raise ShapeMismatchError(
                f"{p}: is {img.shape[1]}x{img.shape[0]}, {files[0]} is {shape[1]}x{shape[0]}: all photos must match"
            )
        if fmt == "ldr":
            ldr = info["ldr"]
            top = 2**ldr.bit_depth - 1
            hi = top - 1 if max_code is None else int(max_code)
            if not 0 <= min_code <= hi <= top:
                raise InputError(f"min_code {min_code} / max_code {hi} must satisfy 0 <= min <= max <= {top}")
            ok = (ldr.codes >= min_code) & (ldr.codes <= hi)
            if not ok.all():
                if sample_mask is None:
                    sample_mask = np.ones((len(files), *shape), bool)
                sample_mask[i] = ok
            img = lin(img, ldr.codes, ldr.bit_depth)
        elif lin.kind != "none":
            raise InputError(f"{p}: linearisation ({lin.source}) applies to LDR photos only; HDR inputs are linear")
        images.append(img)
    report(progress, 1.0, "photos read")
    user = None
    if mask is not None:
        if isinstance(mask, str | Path):
            user = load_mask(mask, shape[:2], invert_mask)
        else:
            user = np.asarray(mask, bool)
            if user.shape != shape[:2]:
                raise ShapeMismatchError(f"the mask is {user.shape}, the photos are {shape[:2]}")
            if invert_mask:
                user = ~user
    if sample_mask is not None:
        if user is not None:
            sample_mask &= user[None, :, :, None]
        combined = sample_mask
    else:
        combined = user
    saturation = float(max_value) if (kind == "hdr" and max_value is not None) else None
    return ImageSequence(paths=files, images=images, mask=combined, kind=kind, saturation=saturation)
