"""Find the shipped shaders and assets, from a checkout or from an installed wheel.

In a checkout they are the top-level folders ``shaders/`` and ``assets/``; a wheel carries
them as the packages ``relightviewer._shaders`` and ``relightviewer._assets``
(``package-dir`` mapping in pyproject.toml).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

__all__ = ["shader_dir", "asset_dir", "shader_source"]

_CHECKOUT_ROOT = Path(__file__).resolve().parent.parent


def _locate(package: str, folder: str) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.submodule_search_locations:
        for location in spec.submodule_search_locations:
            path = Path(location)
            if path.is_dir():
                return path
    path = _CHECKOUT_ROOT / folder
    if path.is_dir():
        return path
    raise FileNotFoundError(f"cannot find the relightviewer {folder}/ folder (broken installation?)")


def shader_dir() -> Path:
    """Folder holding the ``*.glsl`` programs."""
    return _locate("relightviewer._shaders", "shaders")


def asset_dir() -> Path:
    """Folder holding the generated default scene (``relightviewer assets build``)."""
    return _locate("relightviewer._assets", "assets")


def shader_source(name: str) -> str:
    """Text of ``shaders/<name>`` (``name`` includes the ``.glsl`` suffix)."""
    return (shader_dir() / name).read_text(encoding="utf-8")
