"""Saving a scene — parts, per-part materials, texture sets, probes — as a ``scene.json`` folder.

:func:`save_scene` writes what :func:`relightviewer.scene.load_scene` reads back
(docs/scene_format.md, version 1), so that a scene edited in the viewer (per-part materials,
replaced wall textures) survives a reload:

- each part's mesh as a Wavefront OBJ (positions, normals, UVs, one ``v/vt/vn`` index per
  corner; 9 significant digits, so float32 vertex data round-trips exactly);
- every material once (parts whose materials are equal share one entry; different materials
  with one name get numbered names);
- textures (texture-set maps and part textures) as linear float32 OpenEXR, each array once —
  exact, whatever the original file was (an sRGB PNG is decoded to linear on load and stays
  linear here);
- probes read from files are copied byte for byte (with their ``time`` and ``layout``), probes
  held only in memory are written as EXR (a ``(6, N, N, 3)`` cube as a horizontal ``strip``).

The folder is assembled in a temporary sibling and renamed into place, so a failed or
cancelled save leaves no half-written scene.  The shipped ``assets/default_scene`` and the
folder a scene was loaded from are never written: saving there raises
:class:`~relightviewer.errors.OutputError` (save a user copy elsewhere).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError, OutputError
from relightviewer.scene.model import Material, Part, Scene

__all__ = [
    "save_scene",
    "check_save_folder",
    "write_obj",
    "material_to_json",
    "protected_folders",
    "SCENE_FORMAT_VERSION",
]

#: The ``scene.json`` version written (docs/scene_format.md).
SCENE_FORMAT_VERSION = 1


def _slug(text: str, fallback: str) -> str:
    """A file-name-safe version of ``text`` (letters, digits, ``-``, ``_``, ``.``)."""
    s = re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text)).strip("._")
    return s or fallback


class _Names:
    """Hands out unique names: ``a``, ``a-2``, ``a-3``, ...  (case-insensitively unique, for
    file systems that fold case)."""

    def __init__(self) -> None:
        self._used: set[str] = set()

    def take(self, wanted: str, suffix: str = "") -> str:
        name, n = wanted, 2
        while (name + suffix).lower() in self._used:
            name = f"{wanted}-{n}"
            n += 1
        self._used.add((name + suffix).lower())
        return name + suffix


def write_obj(path, part: Part) -> None:
    """Write one part's mesh as OBJ (``v``, ``vt``, ``vn`` and ``f a/a/a`` faces), atomically.

    Parameters
    ----------
    path : path-like
        The ``.obj`` file.
    part : Part
        ``positions (N, 3)``, ``normals (N, 3)``, ``uvs (N, 2)`` float32 and ``indices (M, 3)``
        uint32; written with 9 significant digits, which reproduces float32 values exactly.
    """
    from relightviewer.imageio import atomic_write_bytes

    def rows(prefix: str, a: np.ndarray) -> str:
        if not len(a):
            return ""
        fmt = prefix + " " + " ".join(["%.9g"] * a.shape[1])
        return "\n".join(fmt % tuple(r) for r in a.astype(np.float64).tolist()) + "\n"

    f = part.indices.astype(np.int64) + 1
    faces = "\n".join("f {0}/{0}/{0} {1}/{1}/{1} {2}/{2}/{2}".format(*t) for t in f.tolist())
    text = (
        f"# relightviewer scene part: {part.name}\no {_slug(part.name, 'part')}\n"
        + rows("v", part.positions)
        + rows("vt", part.uvs)
        + rows("vn", part.normals)
        + faces
        + "\n"
    )
    atomic_write_bytes(Path(path), text.encode("ascii"))


def material_to_json(material: Material) -> dict:
    """The ``materials`` entry of one material: its type and every parameter (also those its
    type does not use, so that switching the type back in the viewer after a reload restores
    them, and the reloaded :class:`Material` equals the saved one)."""
    return {
        "type": material.type,
        "albedo": [float(v) for v in material.albedo],
        "f0": [float(v) for v in material.f0],
        "ior": float(material.ior),
        "tint": [float(v) for v in material.tint],
        "roughness": float(material.roughness),
    }


def protected_folders() -> list[Path]:
    """Folders :func:`save_scene` never writes into: the shipped ``assets/default_scene``."""
    from relightviewer.scene import default_scene_path

    path = default_scene_path()
    folders = [path.parent] if path is not None else []
    try:
        from relightviewer.resources import asset_dir

        folders.append(asset_dir() / "default_scene")
    except FileNotFoundError:
        pass
    return [f.resolve() for f in folders]


def _same_folder(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def check_save_folder(scene: Scene, folder, overwrite: bool = False) -> None:
    """Raise :class:`~relightviewer.errors.OutputError` unless :func:`save_scene` may write
    ``scene`` into ``folder`` (the checks it makes first; the viewer runs them before it starts
    the save in the background, so the dialog can show the problem)."""
    folder = Path(folder).expanduser()
    if folder.suffix.lower() == ".json":
        raise OutputError(f"{folder}: give the folder to save the scene into, not a .json file")
    resolved = folder.resolve()
    for protected in protected_folders():
        if _same_folder(folder, protected) or resolved.is_relative_to(protected):
            raise OutputError(f"{folder}: is the shipped default scene, which is never overwritten; "
                              "save a copy to another folder")  # fmt: skip
    if scene.root is not None:
        root = Path(scene.root).resolve()
        if _same_folder(folder, root):
            raise OutputError(f"{folder}: the scene was loaded from this folder; save it to another one")
        if overwrite and folder.exists() and root.is_relative_to(resolved):
            raise OutputError(f"{folder}: holds the folder the scene was loaded from ({root}); "
                              "replacing it would delete the scene's files; save to another folder")  # fmt: skip
    if folder.exists():
        if not folder.is_dir():
            raise OutputError(f"{folder}: exists and is not a folder")
        if any(folder.iterdir()):
            if not (folder / "scene.json").exists():
                raise OutputError(f"{folder}: exists and holds other files (not a scene folder); choose a new folder")
            if not overwrite:
                raise OutputError(f"{folder}: a scene is already saved there; choose another folder or replace it")
    if not folder.parent.exists():
        raise OutputError(f"{folder}: the folder {folder.parent} does not exist")


def save_scene(scene: Scene, folder, *, name: str | None = None, default_probe: str | None = None,
               overwrite: bool = False, progress=None) -> Path:  # fmt: skip
    """Write ``scene`` as a scene folder (``scene.json`` + the files it names).

    Parameters
    ----------
    scene : Scene
        The scene as shown (its parts' current materials and textures are written).
    folder : path-like
        The folder to create.  It must not be the shipped default scene nor the folder the scene
        was loaded from (``scene.root``).
    name : str, optional
        The scene's ``name`` in ``scene.json`` (default: ``scene.name``).
    default_probe : str, optional
        The probe to light with when the saved scene opens (default: ``scene.default_probe``);
        must be one of the scene's probes.
    overwrite : bool
        Replace an existing scene folder (one holding a ``scene.json``) at ``folder``; without it
        an existing non-empty folder is an error.
    progress : callable, optional
        ``progress(fraction, message)``; raising :class:`~relightviewer.errors.CancelledError`
        from it stops the save and leaves nothing behind.

    Returns
    -------
    Path
        The written ``scene.json``.

    Raises
    ------
    OutputError
        A protected folder, the scene's own folder, an existing folder without ``overwrite``, or
        a write that failed.
    InputError
        A ``default_probe`` that is not one of the scene's probes, or a probe file that vanished.
    """
    folder = Path(folder).expanduser()
    report = progress or (lambda fraction, message="": None)
    check_save_folder(scene, folder, overwrite)
    probe_names = scene.probe_names()
    default_probe = scene.default_probe if default_probe is None else default_probe
    if default_probe is not None and default_probe not in probe_names:
        raise InputError(f"default probe {default_probe!r} is not one of the scene's probes "
                         f"({', '.join(probe_names) or 'none'})")  # fmt: skip

    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.saving-", dir=folder.parent))
    except OSError as exc:
        raise OutputError(f"{folder}: cannot write into {folder.parent} ({exc.strerror})") from exc
    try:
        os.chmod(tmp, 0o755)  # mkdtemp's 0700 is for the temporary name only
        _write_folder(scene, tmp, name, default_probe, report)
        report(0.99, "moving into place")
        _move_into_place(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    report(1.0, f"saved {folder / 'scene.json'}")
    return folder / "scene.json"


def _move_into_place(tmp: Path, folder: Path) -> None:
    try:
        if folder.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.replaced-", dir=folder.parent))
            os.replace(folder, old / folder.name)
            try:
                os.replace(tmp, folder)
            except OSError:
                os.replace(old / folder.name, folder)  # put the previous scene back
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, folder)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot move the saved scene into place ({exc.strerror})") from exc


def _write_folder(scene: Scene, out: Path, name: str | None, default_probe: str | None, report) -> None:
    from relightviewer.imageio import write_image

    files = _Names()
    files.take("scene", ".json")
    written_arrays: dict[int, str] = {}  # id(array) -> file name (one shared array, one file)
    keep_alive: list[np.ndarray] = []

    def image_file(image: np.ndarray, stem: str) -> str:
        key = id(image)
        if key not in written_arrays:
            fname = files.take(_slug(stem, "texture"), ".exr")
            write_image(out / fname, np.ascontiguousarray(image, dtype=np.float32))
            written_arrays[key] = fname
            keep_alive.append(image)
        return written_arrays[key]

    total = len(scene.parts) + len(scene.texture_sets) + len(scene.probes) + 1
    done = 0

    def step(message: str) -> None:
        nonlocal done
        report(0.95 * done / total, message)
        done += 1

    # materials: equal ones shared, names unique
    material_names = _Names()
    materials: dict[Material, str] = {}
    materials_doc: dict[str, dict] = {}
    for part in scene.parts:
        m = part.material
        if m not in materials:
            key = material_names.take(_slug(m.name, m.type))
            materials[m] = key
            materials_doc[key] = material_to_json(m)

    texture_sets_doc: dict[str, dict] = {}
    for set_name, ts in scene.texture_sets.items():
        step(f"texture set {set_name}")
        spec = {}
        for slot in ("radiance", "reflectance", "texture"):
            image = getattr(ts, slot)
            if image is not None:
                spec[slot] = image_file(image, f"{set_name}_{slot}")
        texture_sets_doc[set_name] = spec

    parts_doc = []
    for part in scene.parts:
        step(f"mesh {part.name}")
        mesh = files.take(_slug(part.name, "part"), ".obj")
        write_obj(out / mesh, part)
        entry: dict = {"name": part.name, "mesh": mesh, "material": materials[part.material], "focus": bool(part.focus)}
        if part.texture_set is not None:
            entry["texture_set"] = part.texture_set
        if part.texture is not None:
            entry["texture"] = image_file(part.texture, f"{part.name}_texture")
        parts_doc.append(entry)

    probes_doc = []
    for probe in scene.probes:
        step(f"probe {probe.name}")
        if probe.file is not None:
            src = Path(probe.file)
            fname = files.take(_slug(src.stem, "probe"), src.suffix.lower())
            try:
                shutil.copyfile(src, out / fname)
            except FileNotFoundError as exc:
                raise InputError(f"{src}: probe {probe.name!r} file not found (moved or deleted?)") from exc
            except OSError as exc:
                raise OutputError(f"{out / fname}: cannot copy probe {probe.name!r} ({exc.strerror})") from exc
            layout = probe.layout
        elif probe.image is not None:
            image, layout = np.asarray(probe.image, dtype=np.float32), probe.layout
            if image.ndim == 4:  # a (6, N, N, 3) cube in memory: a horizontal strip in the file
                from relightviewer.probe.convert import cube_to_layout

                image, layout = cube_to_layout(image, "strip"), "strip"
            fname = files.take(_slug(probe.name, "probe"), ".exr")
            write_image(out / fname, np.ascontiguousarray(image))
        else:
            raise InputError(f"probe {probe.name!r} has neither a file nor an image to save")
        entry = {"name": probe.name, "file": fname}
        if probe.time is not None:
            entry["time"] = float(probe.time)
        if layout is not None:
            entry["layout"] = layout
        probes_doc.append(entry)

    step("scene.json")
    doc: dict = {
        "version": SCENE_FORMAT_VERSION,
        "name": str(name if name is not None else scene.name),
        "units": scene.units,
        "parts": parts_doc,
        "texture_sets": texture_sets_doc,
        "materials": materials_doc,
        "probes": probes_doc,
    }
    if default_probe is not None:
        doc["default_probe"] = default_probe
    from relightviewer.imageio import atomic_write_bytes

    atomic_write_bytes(out / "scene.json", (json.dumps(doc, indent=2) + "\n").encode("utf-8"))
    keep_alive.clear()

