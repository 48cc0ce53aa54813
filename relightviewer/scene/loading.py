"""Loading scenes (``scene.json``, docs/scene_format.md) and users' models through trimesh.

- :func:`load_scene` reads a scene folder (or its ``scene.json``) into a :class:`~relightviewer.scene.model.Scene`.
- :func:`load_model` wraps any model trimesh reads (OBJ, glTF/GLB, PLY, ...) with its UVs and
  textures into the same structure, placed at the centre of the probe (the origin) standing on
  y = 0 and scaled to a sensible size (:func:`place_parts`).
- :func:`load_texture` reads a base texture, decoding sRGB-encoded 8/16-bit images to linear.

Every user mistake raises :class:`~relightviewer.errors.InputError` or
:class:`~relightviewer.errors.FormatError` naming the file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError, InputError
from relightviewer.scene.model import MATERIAL_TYPES, Material, Part, ProbeSource, Scene, TextureSet, default_material
from relightviewer.validate import check_image

__all__ = [
    "load_scene",
    "load_model",
    "load_texture",
    "place_parts",
    "srgb_to_linear",
    "MODEL_SUFFIXES",
    "DEFAULT_MODEL_SIZE",
]

#: File suffixes :func:`load_model` accepts (what trimesh reads with geometry, UVs and textures).
MODEL_SUFFIXES = (".obj", ".gltf", ".glb", ".ply", ".off", ".stl", ".dae", ".3mf")

#: Largest bounding-box side (scene units, metres) a user's model is scaled to.
DEFAULT_MODEL_SIZE = 20.0

_LINEAR_SUFFIXES = (".hdr", ".pic", ".rgbe", ".exr")

#: Part names the camera does not frame unless the part says ``"focus": true`` (a large ground
#: plane would otherwise push the camera far away).
_GROUND_NAMES = ("ground", "terrain", "floor", "lawn")


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding of values in [0, 1]; float32 out."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def load_texture(path, *, srgb: bool | None = None) -> np.ndarray:
    """Read a base texture as ``(H, W, 3) float32`` linear.

    ``srgb=None`` decodes LDR files (PNG, JPEG, TIFF) from sRGB and leaves HDR files
    (``.hdr``, ``.exr``) as they are.
    """
    from relightviewer.imageio import read_image

    path = Path(path)
    image = read_image(path)
    if srgb is None:
        srgb = path.suffix.lower() not in _LINEAR_SUFFIXES
    return srgb_to_linear(np.clip(image, 0.0, 1.0)) if srgb else np.ascontiguousarray(image, dtype=np.float32)


def _pil_to_linear(image) -> np.ndarray:
    rgb = np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0
    return srgb_to_linear(rgb)


def _trimesh_parts(path: Path, scene_or_mesh) -> list[Part]:
    """Flatten a trimesh Scene/Trimesh into parts (node transforms applied)."""
    import trimesh

    if isinstance(scene_or_mesh, trimesh.Trimesh):
        items = [(path.stem, scene_or_mesh)]
    elif isinstance(scene_or_mesh, trimesh.Scene):
        items = []
        for node in scene_or_mesh.graph.nodes_geometry:
            transform, geom_name = scene_or_mesh.graph[node]
            geom = scene_or_mesh.geometry[geom_name]
            if not isinstance(geom, trimesh.Trimesh):
                continue
            mesh = geom.copy()
            mesh.apply_transform(transform)
            items.append((str(node), mesh))
    else:
        raise FormatError(f"{path}: trimesh read a {type(scene_or_mesh).__name__}, not a triangle mesh")
    parts = []
    for name, mesh in items:
        if len(mesh.faces) == 0:
            continue
        n = len(mesh.vertices)
        uvs = np.zeros((n, 2), dtype=np.float32)
        texture = None
        albedo = (1.0, 1.0, 1.0)
        visual = mesh.visual
        if isinstance(visual, trimesh.visual.TextureVisuals):
            if visual.uv is not None and len(visual.uv) == n:
                uvs = np.asarray(visual.uv, dtype=np.float32)
            mat = visual.material
            image = getattr(mat, "baseColorTexture", None)
            if image is None:
                image = getattr(mat, "image", None)
            if image is not None:
                texture = _pil_to_linear(image)
            factor = getattr(mat, "baseColorFactor", None)
            if factor is not None:
                f = np.asarray(factor, dtype=np.float64)[:3]
                f = f / 255.0 if f.max() > 1.0 else f
                albedo = tuple(float(v) for v in srgb_to_linear(f))
        normals = np.asarray(mesh.vertex_normals, dtype=np.float64)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 1e-12, normals / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])
        parts.append(
            Part(
                name=name,
                positions=np.asarray(mesh.vertices, dtype=np.float32),
                normals=normals.astype(np.float32),
                uvs=uvs,
                indices=np.asarray(mesh.faces, dtype=np.uint32),
                material=Material(name, "diffuse", albedo=albedo),
                texture=texture,
            )
        )
    if not parts:
        raise FormatError(f"{path}: no triangle geometry in the file")
    return parts


def _read_trimesh(path: Path):
    import trimesh

    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a model file")
    try:
        return trimesh.load(path, process=False, maintain_order=True)
    except Exception as exc:  # trimesh's loaders raise anything from ValueError to struct.error
        raise FormatError(f"{path}: cannot read the model ({type(exc).__name__}: {exc})") from exc


def place_parts(parts: list[Part], size: float | None = DEFAULT_MODEL_SIZE, up: str = "y") -> float:
    """Place parts at the probe centre in place: footprint centred on the origin, standing on
    y = 0, uniformly scaled so the largest bounding-box side is ``size`` (``None`` keeps the
    scale).  ``up="z"`` first turns a Z-up model into the project's Y-up frame.

    Returns the scale factor applied.
    """
    if up not in ("y", "z"):
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    if up == "z":  # (x, y, z) -> (x, z, -y): +Z becomes +Y, right-handed
        rot = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
        for p in parts:
            p.positions = np.ascontiguousarray(p.positions @ rot.T.astype(np.float32))
            p.normals = np.ascontiguousarray(p.normals @ rot.T.astype(np.float32))
    lo = np.min([p.positions.min(axis=0) for p in parts], axis=0).astype(np.float64)
    hi = np.max([p.positions.max(axis=0) for p in parts], axis=0).astype(np.float64)
    extent = float((hi - lo).max())
    scale = 1.0 if size is None or extent <= 0 else float(size) / extent
    offset = np.array([(lo[0] + hi[0]) / 2.0, lo[1], (lo[2] + hi[2]) / 2.0])
    for p in parts:
        p.positions = ((p.positions.astype(np.float64) - offset) * scale).astype(np.float32)
    return scale


def load_model(
    path,
    *,
    texture=None,
    material: str | Material | None = None,
    size: float | None = DEFAULT_MODEL_SIZE,
    up: str = "y",
) -> Scene:
    """A user's model as a :class:`Scene` (no probes; the viewer keeps its current probe).

    Parameters
    ----------
    path : path-like
        OBJ, glTF/GLB, PLY, ... (anything trimesh reads as triangles); UVs and base-colour textures
        (glTF ``baseColorTexture``, OBJ ``map_Kd``) are kept and decoded from sRGB.
    texture : path-like or (H, W, 3) float32, optional
        Base texture for every part (e.g. an OBJ without an .mtl); overrides the file's.
    material : str or Material, optional
        Material type (or full material) for every part; default diffuse.
    size : float or None
        Largest bounding-box side after placement (``None`` keeps the model's own units).
    up : {"y", "z"}
        The model's up axis.
    """
    path = Path(path)
    if path.suffix.lower() not in MODEL_SUFFIXES:
        raise InputError(f"{path}: not a model file this viewer reads (suffixes: {', '.join(MODEL_SUFFIXES)})")
    parts = _trimesh_parts(path, _read_trimesh(path))
    if texture is not None:
        tex = load_texture(texture) if not isinstance(texture, np.ndarray) else check_image(texture, "texture")
        for p in parts:
            p.texture = tex
    if material is not None:
        mat = material if isinstance(material, Material) else default_material(material)
        for p in parts:
            p.material = mat
    place_parts(parts, size=size, up=up)
    return Scene(name=path.stem, parts=parts, root=path.parent, units="m" if size is None else "scaled")


# -- scene.json ---------------------------------------------------------------------------------


def _vec3(where: str, value, default) -> tuple[float, float, float]:
    if value is None:
        return default
    try:
        v = tuple(float(x) for x in value)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"{where}: expected 3 numbers, got {value!r}") from exc
    if len(v) != 3:
        raise FormatError(f"{where}: expected 3 numbers, got {value!r}")
    return v


def _parse_material(where: str, name: str, spec: dict) -> Material:
    if not isinstance(spec, dict):
        raise FormatError(f"{where}: material {name!r} must be an object")
    kind = spec.get("type", "diffuse")
    if kind not in MATERIAL_TYPES:
        raise FormatError(f"{where}: material {name!r} has type {kind!r}; use one of {', '.join(MATERIAL_TYPES)}")
    base = default_material(kind, name)
    try:
        return Material(
            name=name,
            type=kind,
            albedo=_vec3(f"{where}: material {name!r} albedo", spec.get("albedo"), base.albedo),
            f0=_vec3(f"{where}: material {name!r} f0", spec.get("f0"), base.f0),
            ior=float(spec.get("ior", base.ior)),
            tint=_vec3(f"{where}: material {name!r} tint", spec.get("tint"), base.tint),
            roughness=float(spec.get("roughness", base.roughness)),
        )
    except ValueError as exc:
        raise FormatError(f"{where}: {exc}") from exc


def load_scene(folder_or_json) -> Scene:
    """Read a scene folder (or its ``scene.json``), docs/scene_format.md version 1.

    Meshes and textures are read now; probes lazily (:meth:`ProbeSource.load`).  A part may carry
    ``"focus": false`` to be left out of camera framing (the default for parts named ground,
    terrain, floor or lawn).
    """
    path = Path(folder_or_json)
    json_path = path / "scene.json" if path.is_dir() else path
    if not json_path.exists():
        raise InputError(f"{json_path}: no such scene file")
    root = json_path.parent
    try:
        doc = json.loads(json_path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise FormatError(f"{json_path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{json_path}: cannot read ({exc})") from exc
    if not isinstance(doc, dict):
        raise FormatError(f"{json_path}: the top level must be an object")
    version = doc.get("version")
    if version != 1:
        raise FormatError(f"{json_path}: unsupported scene version {version!r} (this viewer reads version 1)")

    def resolve(rel, what: str) -> Path:
        if not isinstance(rel, str) or not rel:
            raise FormatError(f"{json_path}: {what} must be a file name, got {rel!r}")
        p = root / rel
        if not p.exists():
            raise InputError(f"{json_path}: {what} {rel!r} not found ({p})")
        return p

    materials = {
        name: _parse_material(str(json_path), name, spec) for name, spec in (doc.get("materials") or {}).items()
    }
    texture_sets = {}
    for name, spec in (doc.get("texture_sets") or {}).items():
        if not isinstance(spec, dict):
            raise FormatError(f"{json_path}: texture set {name!r} must be an object")
        unknown = set(spec) - {"radiance", "reflectance", "texture"}
        if unknown:
            raise FormatError(f"{json_path}: texture set {name!r} has unknown maps {sorted(unknown)}")
        maps = {key: load_texture(resolve(rel, f"texture set {name!r} {key}")) for key, rel in spec.items()}
        texture_sets[name] = TextureSet(**maps)

    parts_doc = doc.get("parts")
    if not isinstance(parts_doc, list) or not parts_doc:
        raise FormatError(f"{json_path}: 'parts' must be a non-empty list")
    parts: list[Part] = []
    for i, spec in enumerate(parts_doc):
        if not isinstance(spec, dict) or "mesh" not in spec:
            raise FormatError(f"{json_path}: part {i} must be an object with a 'mesh'")
        pname = spec.get("name", f"part{i}")
        mesh_path = resolve(spec["mesh"], f"part {pname!r} mesh")
        mname = spec.get("material")
        if mname is None:
            material = default_material("diffuse", "diffuse")
        elif mname in materials:
            material = materials[mname]
        else:
            raise FormatError(f"{json_path}: part {pname!r} names material {mname!r}, which 'materials' lacks")
        tset = spec.get("texture_set")
        if tset is not None and tset not in texture_sets:
            raise FormatError(f"{json_path}: part {pname!r} names texture set {tset!r}, which 'texture_sets' lacks")
        texture = load_texture(resolve(spec["texture"], f"part {pname!r} texture")) if "texture" in spec else None
        focus = spec.get("focus", str(pname).lower() not in _GROUND_NAMES)
        if not isinstance(focus, bool):
            raise FormatError(f"{json_path}: part {pname!r} 'focus' must be true or false, got {focus!r}")
        for k, sub in enumerate(_trimesh_parts(mesh_path, _read_trimesh(mesh_path))):
            sub.name = pname if k == 0 else f"{pname}.{k}"
            sub.material = material
            sub.texture = texture if texture is not None else sub.texture
            sub.texture_set = tset
            sub.focus = focus
            parts.append(sub)

    probes = []
    for i, spec in enumerate(doc.get("probes") or []):
        if not isinstance(spec, dict) or "file" not in spec:
            raise FormatError(f"{json_path}: probe {i} must be an object with a 'file'")
        name = spec.get("name", Path(spec["file"]).stem)
        time = spec.get("time")
        probes.append(
            ProbeSource(
                name=name,
                file=resolve(spec["file"], f"probe {name!r} file"),
                time=None if time is None else float(time),
                layout=spec.get("layout"),
            )
        )
    default_probe = doc.get("default_probe", probes[0].name if probes else None)
    if default_probe is not None and default_probe not in {p.name for p in probes}:
        raise FormatError(f"{json_path}: default_probe {default_probe!r} is not one of the probes")
    return Scene(
        name=str(doc.get("name", root.name)),
        parts=parts,
        texture_sets=texture_sets,
        probes=probes,
        default_probe=default_probe,
        units=str(doc.get("units", "m")),
        root=root,
    )
