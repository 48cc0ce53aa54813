"""Read and write light probes in any file layout, detecting the layout when not given.

Detection (:func:`detect_layout`), in order:

1. six separate face files (``faces``): a folder holding ``px nx py ny pz nz`` images, a path
   with a ``{face}`` placeholder, a sequence of six paths, or a path whose stem ends in
   ``_px`` / ``-px`` / ``px`` ... with its five siblings present;
2. the OpenEXR ``envmap`` attribute: ``latlong`` → ``latlong``, ``cube`` → ``strip`` (OpenEXR
   stores cube maps as a vertical strip of six faces); such a file's pixels sit where OpenEXR's
   ``ImfEnvmap`` puts them, so it is resampled onto this project's pixel grid as it is read
   (and written on OpenEXR's grid, :mod:`relightviewer.probe.imf_envmap`);
3. the aspect ratio: 2:1 → ``latlong``, 1:6 → ``strip``, 4:3 → ``cross-h``, 3:4 → ``cross-v``;
   a square image is an ``angular`` map or a ``mirrorball``, which the pixels cannot tell apart:
   the file name decides (``ball``, ``mirror``, ``chrome``, ``sphere`` → mirror ball; ``angular``,
   ``angmap``, ``probe`` → angular), otherwise an :class:`~relightviewer.errors.InputError` asks
   for the layout.

Face files hold the GL faces exactly as they upload to ``texture_cube`` (row 0 of the image is
t = 0), named ``<stem>_px<suffix>`` ... ``<stem>_nz<suffix>``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError, InputError, OptionError, ShapeMismatchError
from relightviewer.imageio import read_image_info, write_image
from relightviewer.probe.convert import LAYOUTS, cube_buffer, layout_size
from relightviewer.probe.layouts import FACE_FILE_SUFFIXES

__all__ = ["read_probe", "from_envmap_grid", "write_probe", "detect_layout", "face_paths", "probe_input_paths",
           "FILE_LAYOUTS"]

#: Layouts that :func:`write_probe` can store (``cube`` is written as six face files).
FILE_LAYOUTS = LAYOUTS

_BALL_WORDS = ("ball", "mirror", "chrome", "sphere")
_ANGULAR_WORDS = ("angular", "angmap", "probe", "lightprobe")
_FACE_RE = re.compile(r"^(?P<stem>.*?)(?P<sep>[_\-.]?)(?P<face>px|nx|py|ny|pz|nz)$", re.IGNORECASE)


def face_paths(path) -> list[Path]:
    """The six face file paths of ``path`` in GL order (+X, −X, +Y, −Y, +Z, −Z).

    ``path`` may contain ``{face}`` (replaced by ``px`` ... ``nz``), name one face file
    (``sky_px.hdr``) or a plain stem (``sky.hdr`` → ``sky_px.hdr`` ...).
    """
    p = str(path)
    if "{face}" in p:
        return [Path(p.replace("{face}", s)) for s in FACE_FILE_SUFFIXES]
    path = Path(p)
    m = _FACE_RE.match(path.stem)
    if m:
        stem, sep = m.group("stem"), m.group("sep")
        upper = m.group("face").isupper()
        return [path.with_name(f"{stem}{sep}{s.upper() if upper else s}{path.suffix}") for s in FACE_FILE_SUFFIXES]
    return [path.with_name(f"{path.stem}_{s}{path.suffix}") for s in FACE_FILE_SUFFIXES]


def _folder_faces(folder: Path) -> list[Path] | None:
    found = []
    for s in FACE_FILE_SUFFIXES:
        hits = sorted(q for q in folder.iterdir() if q.is_file() and _FACE_RE.match(q.stem) and
                      _FACE_RE.match(q.stem).group("face").lower() == s)  # fmt: skip
        if len(hits) != 1:
            return None
        found.append(hits[0])
    return found


def _faces_source(path) -> list[Path] | None:
    """The six face files ``path`` denotes, or None when it denotes one image file."""
    if isinstance(path, Sequence) and not isinstance(path, str | bytes):
        paths = [Path(p) for p in path]
        if len(paths) != 6:
            raise InputError(f"a cube map from separate faces needs six files (+X −X +Y −Y +Z −Z), got {len(paths)}")
        return paths
    p = Path(path)
    if p.is_dir():
        faces = _folder_faces(p)
        if faces is None:
            raise InputError(
                f"{p}: a folder of cube faces must hold exactly one file each named *px, *nx, *py, *ny, *pz, *nz"
            )
        return faces
    if "{face}" in str(p):
        return face_paths(p)
    if p.is_file():
        if _FACE_RE.match(p.stem) and all(q.is_file() for q in face_paths(p)):
            return face_paths(p)
        return None
    candidates = face_paths(p)
    if all(q.is_file() for q in candidates):
        return candidates
    return None


def detect_layout(shape: tuple[int, ...], info: dict | None = None, path=None) -> str:
    """Layout name of an image of ``shape`` (H, W, ...) with reader ``info`` (see module doc)."""
    info = info or {}
    h, w = int(shape[0]), int(shape[1])
    where = f"{path}: " if path is not None else ""
    env = info.get("envmap")
    if env == "latlong":
        if w != 2 * h:
            raise FormatError(f"{where}tagged as a lat-long envmap but is {w}×{h}, not 2:1")
        return "latlong"
    if env == "cube":
        if h != 6 * w:
            raise FormatError(f"{where}tagged as a cube envmap but is {w}×{h}, not a 1:6 vertical strip")
        return "strip"
    if w == 2 * h:
        return "latlong"
    if h == 6 * w:
        return "strip"
    if 3 * w == 4 * h:
        return "cross-h"
    if 4 * w == 3 * h:
        return "cross-v"
    if w == h:
        name = Path(str(path)).stem.lower() if path is not None else ""
        if any(k in name for k in _BALL_WORDS):
            return "mirrorball"
        if any(k in name for k in _ANGULAR_WORDS):
            return "angular"
        raise OptionError(
            f"{where}a square {w}×{h} image is either an angular map or a mirror ball; "
            "say which: set {layout} to angular or mirrorball", layout="the layout"
        )
    raise OptionError(
        f"{where}cannot tell the probe layout of a {w}×{h} image (lat-long is 2:1, strip 1:6, "
        "cross-h 4:3, cross-v 3:4, angular/mirrorball 1:1); set {layout}", layout="the layout"
    )


def read_probe(path, layout: str | None = None, *, envmap_grid: bool = False):
    """Read a light probe; returns ``(image, layout)``.

    Parameters
    ----------
    path : path, str with ``{face}``, folder or sequence of six paths
        The probe file (any format :func:`relightviewer.imageio.read_image` reads) or its six
        faces.
    layout : str, optional
        One of :data:`relightviewer.probe.convert.LAYOUTS`; detected when None.

    Returns
    -------
    image : (H, W, 3) or (6, N, N, 3) float32
        The probe in its own layout (faces: the GL cube).
    layout : str
        The given or detected layout name.

    With ``envmap_grid=True`` the result is ``(image, layout, envmap)``: a file tagged with the
    OpenEXR ``envmap`` attribute of its layout comes as stored, on ImfEnvmap's grid, with
    ``envmap`` ``"latlong"`` or ``"cube"`` (None for every other probe, on this project's grid).
    """
    if envmap_grid:
        return _read_probe(path, layout)
    image, layout, envmap = _read_probe(path, layout)
    return from_envmap_grid(image, layout, envmap), layout


def _read_probe(path, layout: str | None) -> tuple[np.ndarray, str, str | None]:
    if layout is not None and layout not in LAYOUTS:
        raise InputError(f"unknown probe layout {layout!r}; use one of {', '.join(LAYOUTS)}")
    faces = None
    if layout in (None, "faces", "cube"):
        faces = _faces_source(path)
    if faces is None and layout in ("faces", "cube"):
        raise InputError(f"{path}: six face files *_px ... *_nz not found")
    if faces is not None:
        cube = None  # each face read into its place (no list of faces next to their stack)
        for f, q in enumerate(faces):
            img, _ = read_image_info(q)
            if cube is None:
                n, first = img.shape[0], img.shape[1]
                cube = cube_buffer(n)  # with room to be padded in place by a conversion
            if img.shape[:2] != (n, n):
                raise ShapeMismatchError(
                    f"{q}: cube faces must all be square and of one size; this one is {img.shape[1]}×{img.shape[0]}, "
                    f"{faces[0].name} is {first}×{n}"
                )
            cube[f] = img
            del img
        return cube, "faces", None
    image, info = read_image_info(path)
    if layout is None:
        layout = detect_layout(image.shape, info, path)
    try:
        layout_size(image, layout)
    except ShapeMismatchError as exc:
        raise ShapeMismatchError(f"{path}: {exc}") from None
    envmap = info.get("envmap")
    return image, layout, envmap if (envmap, layout) in (("latlong", "latlong"), ("cube", "strip")) else None


def from_envmap_grid(image, layout: str, envmap: str | None):
    """A probe as :func:`read_probe` with ``envmap_grid=True`` returns it, on this project's grid:
    a tagged OpenEXR envmap is resampled from ImfEnvmap's grid (in place), anything else returned."""
    from relightviewer.probe import imf_envmap

    if envmap == "latlong":
        return imf_envmap.latlong_from_imf(image)
    if envmap == "cube":
        return imf_envmap.strip_from_imf(image)
    return image


def write_probe(path, image, layout: str, *, openexr_envmap: bool = False, **options) -> list[Path]:
    """Write a probe in ``layout``; returns the paths written.

    ``faces`` and ``cube`` arrays ``(6, N, N, 3)`` are written as six face files (see
    :func:`face_paths`).  With ``openexr_envmap=True`` an ``.exr`` lat-long or strip is written
    as an OpenEXR environment map: resampled onto ImfEnvmap's pixel grid and tagged with the
    ``envmap`` attribute (what ``probe convert`` writes); otherwise the array is written as it is,
    untagged (an explicit ``envmap=`` option tags an image that is already on ImfEnvmap's grid).
    ``options`` go to :func:`relightviewer.imageio.write_image`.
    """
    if layout not in LAYOUTS:
        raise InputError(f"unknown probe layout {layout!r}; use one of {', '.join(LAYOUTS)}")
    try:
        layout_size(image, layout)
    except ShapeMismatchError as exc:
        raise ShapeMismatchError(f"{path}: {exc}") from None
    image = np.asarray(image, dtype=np.float32)
    if layout in ("faces", "cube"):
        paths = face_paths(path)
        for q, face in zip(paths, image):
            write_image(q, face, **options)
        return paths
    path = Path(path)
    if openexr_envmap and path.suffix.lower() == ".exr" and layout in ("latlong", "strip"):
        from relightviewer.probe import imf_envmap

        options = dict(options, envmap="latlong" if layout == "latlong" else "cube")
        image = imf_envmap.latlong_to_imf(image) if layout == "latlong" else imf_envmap.strip_to_imf(image)
    write_image(path, image, **options)
    return [path]


def probe_input_paths(path) -> list[Path]:
    """Every file :func:`read_probe` would read for ``path`` (for ``check_outputs``)."""
    faces = _faces_source(path)
    return list(faces) if faces is not None else [Path(path)]


#: Suffixes whose writers take row bands (RGBE row by row, OpenEXR by scanline chunks, PFM at
#: each row's offset); 8-bit pictures (:data:`relightviewer.imageio.LDR_SUFFIXES`) stream too.
BAND_SUFFIXES = (".hdr", ".pic", ".rgbe", ".exr", ".pfm")
#: An 8-bit output's codes above this size are spooled to an unnamed file beside the output
#: while its bands are made, and encoded once the source is released (a 16k lat-long: 403 MB).
_CODES_IN_MEMORY = 64 << 20


def writes_in_bands(path, layout: str, **options) -> bool:
    """Whether :func:`stream_probe` streams ``layout`` to ``path`` (every face file of a cube
    too): Radiance, PFM, OpenEXR (an ``.exr`` lat-long or cube strip onto ImfEnvmap's grid as it
    goes, a strip's faces padded from the few neighbour texels fetched first) and 8-bit
    pictures; not with other ``options`` than ``half``."""
    from relightviewer.imageio import LDR_SUFFIXES

    suffix = Path(str(path)).suffix.lower()
    return not set(options) - {"half"} and suffix in (*BAND_SUFFIXES, *LDR_SUFFIXES)


def write_probe_bands(path, conv, layout: str, *, half: bool = False) -> list[Path]:
    """:func:`stream_probe` of an HDR output; returns the paths written."""
    return stream_probe(path, conv, layout, half=half)[0]


def stream_probe(path, conv, layout: str, *, half: bool = False, tone=None, rows: int | None = None):
    """Write the output of :func:`relightviewer.probe.convert.convert_probe_bands` band by band,
    the file :func:`write_probe` (``openexr_envmap=True``) writes of ``conv.full()`` — for an
    8-bit output tone-mapped by ``tone`` (:class:`relightviewer.tasks.ldr_output.ToneMapping`,
    default Reinhard with auto exposure) as :func:`relightviewer.tasks.ldr_output.tonemap_output`
    maps the whole image, every face with one exposure.  Returns ``(paths, applied tone or
    None)``.  Memory: one band of rows (an 8-bit picture is encoded whole once ``conv`` is
    released: 7 bytes a pixel for Pillow).  ``rows``: rows a band (default ``conv``'s, ~16 MB).
    Formats and options :func:`writes_in_bands` refuses are made whole and written by
    :func:`write_probe`."""
    from relightviewer.imageio import LDR_SUFFIXES
    from relightviewer.imageio.exr import write_exr_bands
    from relightviewer.imageio.pfm import write_pfm_bands
    from relightviewer.imageio.rgbe import write_rgbe_bands

    options = {"half": True} if half else {}
    if not writes_in_bands(path, layout, **options):
        return write_probe(path, conv.full(), layout, openexr_envmap=True, **options), None
    shape = conv.file_shape()
    path = Path(path)
    if path.suffix.lower() in LDR_SUFFIXES:
        return _stream_ldr(path, conv, layout, shape, tone, rows)

    def write(q: Path, h: int, w: int, bands) -> None:
        suffix = q.suffix.lower()
        if suffix == ".exr":
            from relightviewer.probe import imf_envmap

            # OpenEXR's envmap grids, as write_probe(openexr_envmap=True) resamples them
            envmap = imf_envmap.ENVMAP_OF.get(layout)
            if envmap == "latlong":
                bands = imf_envmap.latlong_bands_to_imf(bands, h, w)
            elif envmap == "cube":  # each face padded with its neighbours' nearest texels, fetched first
                ring = conv.file_pixels(*imf_envmap.strip_ring_positions(w))
                bands = imf_envmap.strip_bands_to_imf(bands, w, ring)
            write_exr_bands(q, h, w, bands, half=half, envmap=envmap)
        elif suffix == ".pfm":
            write_pfm_bands(q, h, w, bands)
        else:
            write_rgbe_bands(q, h, w, bands)

    if layout in ("faces", "cube"):
        paths = face_paths(path)
        for f, q in enumerate(paths):
            write(q, shape[1], shape[2], conv.bands(rows, face=f))
        return paths, None
    write(path, shape[0], shape[1], conv.bands(rows))
    return [path], None


def _stream_ldr(path: Path, conv, layout: str, shape, tone, rows: int | None):
    """:func:`stream_probe` of an 8-bit picture (or six): metered on the grid of pixels
    :func:`relightviewer.exposure.key_value_exposure` reads of the whole image (those pixels
    alone are made first), then tone-mapped band by band into the codes of each file."""
    import math
    import tempfile
    from dataclasses import replace

    from relightviewer.imageio import write_ldr
    from relightviewer.tasks.ldr_output import ToneMapping

    tone = tone or ToneMapping()
    h, w = int(np.prod(shape[:-2])), int(shape[-2])  # the image metered: faces as their (6N, N) stack
    meter = 1 << 18  # ToneMapping.resolve's grid: key_value_exposure's default max_samples
    step = max(1, math.ceil(math.sqrt(h * w / meter)))
    at_y, at_x = np.meshgrid(np.arange(0, h, step), np.arange(0, w, step), indexing="ij")
    needs_meter = tone.op != "none" and tone.exposure == "auto"
    grid = conv.file_pixels(at_y, at_x) if needs_meter else np.zeros((1, 1, 3), np.float32)
    applied = tone.resolve(grid, max_samples=grid.shape[0] * grid.shape[1])
    del grid, at_y, at_x
    faces = layout in ("faces", "cube")
    paths = face_paths(path) if faces else [path]
    at_255 = 0
    for f, q in enumerate(paths):
        fh, fw = (shape[1], shape[2]) if faces else (shape[0], shape[1])
        spool = None
        if fh * fw * 3 > _CODES_IN_MEMORY:  # unnamed: nothing is left behind, whatever happens
            special = q.exists() and not q.is_file()  # /dev/null ...: its folder is no place for it
            spool = tempfile.TemporaryFile(dir=None if special else q.parent, prefix=".rv-codes-")
        codes = None if spool is not None else np.empty((fh, fw, 3), np.uint8)
        y = 0
        for band in conv.bands(rows, face=f if faces else None):
            levels, done = applied.apply(band)
            if done.clipped is not None:
                at_255 += round(done.clipped * band.shape[0] * band.shape[1])
            # write_ldr's rounding of float levels: the codes tone mapping gave
            band_codes = np.round(np.clip(levels, 0.0, 1.0) * 255).astype(np.uint8)
            del levels
            if spool is None:
                codes[y : y + len(band_codes)] = band_codes
            else:
                spool.write(band_codes.tobytes())
            y += len(band_codes)
        band = band_codes = None  # a band may be a view of the source (an unchanged probe): let it go
        if f == len(paths) - 1:
            conv.release()  # the source is no longer needed: its memory holds the encoder's
        if spool is not None:
            spool.seek(0)
            codes = np.empty((fh, fw, 3), np.uint8)
            view, got = memoryview(codes).cast("B"), 0
            while got < codes.nbytes:
                k = spool.readinto(view[got:])
                if not k:
                    raise OSError(f"{q}: the spooled codes came back short ({got} of {codes.nbytes} bytes)")
                got += k
            del view
            spool.close()
        write_ldr(q, codes)
        del codes
    if applied.op != "ev":
        applied = replace(applied, clipped=at_255 / (h * w) if h * w else 0.0)
    return paths, applied
