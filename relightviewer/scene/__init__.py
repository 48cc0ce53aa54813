"""Scenes: the building model, materials, texture sets and probes (pure Python/numpy + trimesh).

- :func:`load_scene` (folder or ``scene.json``, docs/scene_format.md), :func:`load_model` (a
  user's OBJ/glTF/GLB/PLY through trimesh, placed at the probe centre and scaled),
  :func:`default_scene` (``assets/default_scene/`` or, while that is missing, a procedural
  fallback built in memory).
"""

from __future__ import annotations

from pathlib import Path

from relightviewer.scene.loading import MODEL_SUFFIXES, load_model, load_scene, load_texture, place_parts
from relightviewer.scene.model import MATERIAL_TYPES, Material, Part, ProbeSource, Scene, TextureSet, default_material

__all__ = [
    "Scene",
    "Part",
    "Material",
    "TextureSet",
    "ProbeSource",
    "MATERIAL_TYPES",
    "MODEL_SUFFIXES",
    "default_material",
    "load_scene",
    "load_model",
    "load_texture",
    "place_parts",
    "default_scene",
    "default_scene_path",
]


def default_scene_path() -> Path | None:
    """``assets/default_scene/scene.json`` when it exists, else ``None``."""
    from relightviewer.resources import asset_dir

    try:
        path = asset_dir() / "default_scene" / "scene.json"
    except FileNotFoundError:
        return None
    return path if path.is_file() else None


def default_scene() -> Scene:
    """The default scene: ``assets/default_scene/`` (written by ``relightviewer assets build``) or,
    only if its ``scene.json`` is missing, the in-memory procedural fallback
    (:func:`relightviewer.scene.procedural.procedural_scene`, ``scene.procedural`` is True)."""
    path = default_scene_path()
    if path is not None:
        return load_scene(path)
    from relightviewer.scene.procedural import procedural_scene

    return procedural_scene()
