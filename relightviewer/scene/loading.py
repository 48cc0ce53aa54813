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
import os
import warnings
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
    "ModelColourWarning",
]

#: File suffixes :func:`load_model` accepts (what trimesh reads with geometry, UVs and textures).
MODEL_SUFFIXES = (".obj", ".gltf", ".glb", ".ply", ".off", ".stl", ".dae", ".3mf")

#: Largest bounding-box side (scene units, metres) a user's model is scaled to.
DEFAULT_MODEL_SIZE = 20.0

_LINEAR_SUFFIXES = (".hdr", ".pic", ".rgbe", ".exr")

#: Part names the camera does not frame unless the part says ``"focus": true`` (a large ground
#: plane would otherwise push the camera far away).
_GROUND_NAMES = ("ground", "terrain", "floor", "lawn")


class ModelColourWarning(UserWarning):
    """A model's colours cannot be drawn exactly as the file gives them (e.g. varying vertex colours)."""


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
    """A PIL image (8- or 16-bit, any mode) as ``(H, W, 3) float32`` linear, decoded from sRGB."""
    if image.mode.startswith("I;16") or image.mode == "I":  # 16-bit grey: PIL's convert("RGB") clips to 8 bits
        grey = np.asarray(image, dtype=np.float64) / 65535.0
        rgb = np.repeat(np.clip(grey, 0.0, 1.0)[..., None], 3, axis=-1)
    else:
        rgb = np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0
    return srgb_to_linear(rgb)


def _is_trimesh_placeholder(material) -> bool:
    """Whether ``material`` is trimesh's stand-in for "no material" (an OBJ with UVs and no .mtl,
    a mesh given UVs only): an unnamed :class:`SimpleMaterial` holding trimesh's 2×2 grey
    ``color_image()`` (100/255) that no file supplied.  It is not the file's base colour."""
    from trimesh.visual.material import SimpleMaterial, color_image

    if not isinstance(material, SimpleMaterial) or material.kwargs:
        return False
    image = material.image
    if image is None:
        return True
    if "file_path" in image.info or image.size != (2, 2):
        return False
    return bool(np.array_equal(np.asarray(image.convert("RGBA")), np.asarray(color_image())))


def _gltf_header(path: Path) -> dict | None:
    """The JSON header of a ``.gltf``/``.glb`` file (None when it cannot be read: trimesh reports that)."""
    try:
        data = path.read_bytes()
        if path.suffix.lower() == ".glb":
            # 12-byte header (magic, version, length), then the first chunk: length, type b"JSON", data
            if len(data) < 20 or data[:4] != b"glTF" or data[16:20] != b"JSON":
                return None
            length = int.from_bytes(data[12:16], "little")
            data = data[20 : 20 + length]
        doc = json.loads(data.decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _gltf_base_factors(path: Path) -> list[tuple[str | None, tuple[float, ...]]]:
    """``(name, baseColorFactor)`` of every material of a glTF file, as written (linear floats)."""
    header = _gltf_header(path)
    out = []
    for mat in (header or {}).get("materials") or []:
        if not isinstance(mat, dict):
            continue
        pbr = mat.get("pbrMetallicRoughness") or {}
        factor = pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]) if isinstance(pbr, dict) else [1.0] * 4
        try:
            out.append((mat.get("name"), tuple(float(v) for v in factor)))
        except (TypeError, ValueError):
            continue
    return out


def _exact_gltf_factor(quantized: np.ndarray, name, file_factors) -> tuple[float, float, float]:
    """The file's float ``baseColorFactor`` behind trimesh's 8-bit copy of it.

    trimesh keeps glTF colour factors as uint8 (0.5 becomes 128/255); the header holds the exact
    floats.  The material whose factor quantizes to the same bytes (and, when named, has the same
    name) gives them; with no unambiguous match the 8-bit value is used (error ≤ 1/510).
    """
    from trimesh.visual.color import to_rgba

    q = np.asarray(quantized, dtype=np.uint8).reshape(-1)[:3]
    matches = {f[:3] for n, f in file_factors if np.array_equal(to_rgba(np.asarray(f))[:3], q)
               and (name is None or n is None or n == name)}
    if len(matches) == 1:
        return tuple(float(v) for v in matches.pop())
    return tuple(float(v) for v in q / 255.0)


def _vertex_colour_albedo(path: Path, visual) -> tuple[float, float, float] | None:
    """A mesh's vertex/face colours as a linear albedo (None when it has none).

    glTF ``COLOR_0`` is linear (spec); PLY, OFF and the others carry display (sRGB) values.  One
    colour over the part is its albedo exactly.  The renderer has no per-vertex colour, so colours
    that vary give their linear mean, with a :class:`ModelColourWarning` saying so.
    """
    kind = getattr(visual, "kind", None)
    if kind not in ("vertex", "face"):
        return None
    colours = np.asarray(visual.vertex_colors if kind == "vertex" else visual.face_colors)[:, :3]
    c = colours.astype(np.float64) / 255.0
    linear = c if path.suffix.lower() in (".gltf", ".glb") else srgb_to_linear(c).astype(np.float64)
    unique = np.unique(colours, axis=0)
    if len(unique) > 1:
        warnings.warn(
            f"{path}: {len(unique)} different {kind} colours; this viewer draws one base colour per part "
            "(or a UV texture), so the part gets their mean — bake them into a texture for the exact look",
            ModelColourWarning,
            stacklevel=4,
        )
    return tuple(float(v) for v in linear.mean(axis=0))


def _base_colour(path: Path, visual, n: int, file_factors):
    """``(uvs (n, 2), texture or None, albedo (3,), material name or None)`` as the file says.

    - glTF: ``baseColorFactor`` is linear, ``baseColorTexture`` sRGB (glTF 2.0 §3.9.2); they multiply.
    - OBJ/MTL: ``Kd`` is linear, ``map_Kd`` sRGB and multiplied by ``Kd`` (the MTL spec); a material
      without ``Kd`` has albedo 1.
    - trimesh's placeholder for "no material" is no base colour at all (albedo 1, no texture).
    - vertex colours: see :func:`_vertex_colour_albedo`.
    """
    import trimesh

    uvs = np.zeros((n, 2), dtype=np.float32)
    texture = None
    albedo = (1.0, 1.0, 1.0)
    name = None
    if isinstance(visual, trimesh.visual.TextureVisuals):
        if visual.uv is not None and len(visual.uv) == n:
            uvs = np.asarray(visual.uv, dtype=np.float32)
        mat = visual.material
        if isinstance(mat, trimesh.visual.material.PBRMaterial):
            name = mat.name
            if mat.baseColorTexture is not None:
                texture = _pil_to_linear(mat.baseColorTexture)
            if mat.baseColorFactor is not None:
                albedo = _exact_gltf_factor(mat.baseColorFactor, getattr(mat, "_name", None), file_factors)
        elif isinstance(mat, trimesh.visual.material.SimpleMaterial) and not _is_trimesh_placeholder(mat):
            name = mat.name
            if mat.image is not None:
                texture = _pil_to_linear(mat.image)
            kd = mat.kwargs.get("kd")
            if kd is not None:
                kd = np.atleast_1d(np.asarray(kd, dtype=np.float64))
                if kd.size == 1:
                    kd = np.repeat(kd, 3)
                if kd.size < 3 or not np.all(np.isfinite(kd[:3])) or kd[:3].min() < 0:
                    raise FormatError(
                        f"{path}: material {mat.name!r} has Kd {mat.kwargs['kd']!r}; expected 3 numbers >= 0"
                    )
                albedo = tuple(float(v) for v in kd[:3])
    else:
        colour = _vertex_colour_albedo(path, visual)
        if colour is not None:
            albedo = colour
    return uvs, texture, albedo, name


def _trimesh_parts(path: Path, scene_or_mesh) -> list[Part]:
    """Flatten a trimesh Scene/Trimesh into parts (node transforms applied), base colours as the
    file says (:func:`_base_colour`)."""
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
    file_factors = _gltf_base_factors(path) if path.suffix.lower() in (".gltf", ".glb") else []
    parts = []
    for name, mesh in items:
        if len(mesh.faces) == 0:
            continue
        n = len(mesh.vertices)
        uvs, texture, albedo, mat_name = _base_colour(path, mesh.visual, n, file_factors)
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
                material=Material(str(mat_name or name), "diffuse", albedo=albedo),
                texture=texture,
            )
        )
    if not parts:
        raise FormatError(f"{path}: no triangle geometry in the file")
    return parts


#: Bytes that never occur in a text model file (OBJ, ASCII PLY/OFF): C0 controls except tab, LF, FF, CR.
_BINARY_BYTES = bytes(set(range(32)) - {9, 10, 12, 13})
_TEXT_SUFFIXES = (".obj",)


def _check_text_model(path: Path) -> None:
    """Refuse binary data in a text format before trimesh tries to guess its encoding."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    bad = next((i for i, b in enumerate(head) if b in _BINARY_BYTES), None)
    if bad is not None:
        raise FormatError(
            f"{path}: not an OBJ model: binary data at byte {bad} (0x{head[bad]:02x}); "
            "an OBJ file is text (v/vt/vn/f lines)"
        )


def _normalise_mtl(data: bytes) -> bytes:
    """MTL text as trimesh parses it: ``Kd 0.3`` (one number: grey, MTL spec) becomes ``Kd 0.3 0.3 0.3``
    — trimesh drops the whole material otherwise."""
    lines = data.splitlines(keepends=True)
    out = []
    for line in lines:
        words = line.split()
        if len(words) == 2 and words[0].lower() in (b"kd", b"ka", b"ks"):
            try:
                float(words[1])
            except ValueError:
                pass  # not a number ("Kd spectral file.rfl" needs a file): trimesh decides
            else:
                ending = line[len(line.rstrip(b"\r\n")):]
                line = b" ".join([words[0]] + [words[1]] * 3) + ending
        out.append(line)
    return b"".join(out)


def _obj_resolver(path: Path):
    """trimesh's file resolver for an OBJ's .mtl and textures, with :func:`_normalise_mtl`; textures
    may sit beside the folder (``../textures/wall.png``, common in exported models)."""
    from trimesh.resolvers import FilePathResolver

    class _ObjResolver(FilePathResolver):
        def get(self, name: str):
            data = super().get(name)
            return _normalise_mtl(data) if str(name).strip().lower().endswith(".mtl") else data

    try:
        return _ObjResolver(str(path), allow_anywhere=True)
    except TypeError:  # trimesh < 5 has no sandbox (and no allow_anywhere)
        return _ObjResolver(str(path))


def _read_simple_obj(path: Path) -> list[Part] | None:
    """The OBJ dialect this project writes (``v``/``vt``/``vn`` per vertex, ``f a/a/a`` triangles,
    no materials: :func:`relightviewer.scene.saving.write_obj`, the generated default scene) read
    with numpy, without importing trimesh (~1.7 s of every viewer start); ``None`` for any other
    file, which trimesh then reads.  The part is the one trimesh gives for such a file."""
    v, vt, vn, f = [], [], [], []
    try:
        text = path.read_text("ascii")
    except (UnicodeDecodeError, OSError):
        return None
    for raw in text.splitlines():
        head, _, rest = raw.strip().partition(" ")
        if head == "v":
            v.append(rest)
        elif head == "vt":
            vt.append(rest)
        elif head == "vn":
            vn.append(rest)
        elif head == "f":
            f.append(rest)
        elif head not in ("", "o", "g", "s") and not head.startswith("#"):
            return None  # mtllib, usemtl, l, p, ...: trimesh's job
    if not v or not f or len(vt) != len(v) or len(vn) != len(v):
        return None
    try:
        pos = np.array(" ".join(v).split(), np.float64).reshape(-1, 3)
        uv = np.array(" ".join(vt).split(), np.float64).reshape(-1, 2)
        nrm = np.array(" ".join(vn).split(), np.float64).reshape(-1, 3)
        corners = np.array([c.split("/") for c in " ".join(f).split()], np.int64)
    except ValueError:
        return None
    if len(pos) != len(v) or corners.ndim != 2 or corners.shape[1] != 3 or len(corners) % 3:
        return None
    if not ((corners[:, 0] == corners[:, 1]) & (corners[:, 0] == corners[:, 2])).all():
        return None
    faces = corners[:, 0].reshape(-1, 3) - 1
    if faces.min() < 0 or faces.max() >= len(pos):
        return None
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(length > 1e-12, nrm / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])
    return [Part(name=path.stem, positions=pos.astype(np.float32), normals=nrm.astype(np.float32),
                 uvs=uv.astype(np.float32), indices=faces.astype(np.uint32),
                 material=Material(path.stem, "diffuse", albedo=(1.0, 1.0, 1.0)))]  # fmt: skip


def _read_parts(path: Path) -> list[Part]:
    """A model file's parts: this project's own OBJ dialect directly, anything else through trimesh."""
    # a missing or unreadable file goes straight to _read_trimesh, whose message names the problem
    if path.suffix.lower() == ".obj" and path.is_file() and os.access(path, os.R_OK):
        _check_text_model(path)
        parts = _read_simple_obj(path)
        if parts is not None:
            return parts
    return _trimesh_parts(path, _read_trimesh(path))


def _read_trimesh(path: Path):
    import trimesh

    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a model file")
    try:
        if path.suffix.lower() in _TEXT_SUFFIXES:
            _check_text_model(path)
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from exc
    try:
        resolver = _obj_resolver(path) if path.suffix.lower() == ".obj" else None
        # not maintain_order: it keeps one vertex per OBJ position, so a corner whose v/vt/vn differ
        # from another corner at that position would get the other's normal and UV
        return trimesh.load(path, process=False, resolver=resolver)
    except ImportError as exc:  # trimesh imports optional packages lazily (encoding detection, XML, ...)
        raise FormatError(
            f"{path}: cannot read the model: trimesh needs the optional package {exc.name or exc} for this file"
        ) from exc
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
        OBJ, glTF/GLB, PLY, ... (anything trimesh reads as triangles).  UVs and the base colour are
        kept exactly as the file says: glTF ``baseColorFactor`` (linear) × ``baseColorTexture``
        (sRGB), MTL ``Kd`` (linear) × ``map_Kd`` (sRGB), one vertex colour (sRGB; linear in glTF);
        a file without any (an OBJ with no .mtl) has albedo 1 and no texture.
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
    parts = _read_parts(path)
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
            material = None  # the mesh file's own base colour (MTL Kd, glTF factor), else diffuse albedo 1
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
        for k, sub in enumerate(_read_parts(mesh_path)):
            sub.name = pname if k == 0 else f"{pname}.{k}"
            sub.material = material if material is not None else sub.material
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
