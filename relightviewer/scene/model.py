"""In-memory scene: parts (triangle meshes), materials, texture sets and probes.

Everything here is numpy and plain Python: the renderer uploads these arrays unchanged.
Geometry is in scene units (metres for the default scene), right-handed, +Y up, the building
centred on the origin standing on y = 0 (docs/scene_format.md).  UVs follow the OBJ/OpenGL
convention (v = 0 at the bottom of the image); textures are ``(H, W, 3) float32`` linear with
row 0 at the top of the image, as everywhere in the project.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.validate import check_array

__all__ = ["MATERIAL_TYPES", "Material", "Part", "TextureSet", "ProbeSource", "Scene", "default_material"]

#: Material types the renderer has shader variants for.
MATERIAL_TYPES = ("diffuse", "mirror", "glass", "glossy")


@dataclass(frozen=True)
class Material:
    """Surface description of one part.

    Attributes
    ----------
    name : str
    type : str
        ``"diffuse"`` (albedo multiplier), ``"mirror"`` (Schlick Fresnel with ``f0``),
        ``"glass"`` (dielectric Fresnel with ``ior``; the transmitted rest shows ``tint`` × the
        diffuse lighting of the interior) or ``"glossy"`` (``roughness`` in [0, 1], ``f0``, lit by
        the prefiltered environment levels).
    albedo : (3,) tuple of float
        Linear diffuse albedo multiplying the base texture (≤ 1 for energy conservation).
    f0 : (3,) tuple of float
        Reflectance at normal incidence (mirror, glossy).
    ior : float
        Index of refraction (glass).
    tint : (3,) tuple of float
        Transmission tint of glass.
    roughness : float
        Glossy roughness in [0, 1].
    """

    name: str = "default"
    type: str = "diffuse"
    albedo: tuple[float, float, float] = (1.0, 1.0, 1.0)
    f0: tuple[float, float, float] = (0.04, 0.04, 0.04)
    ior: float = 1.5
    tint: tuple[float, float, float] = (0.6, 0.7, 0.7)
    roughness: float = 0.3

    def __post_init__(self) -> None:
        if self.type not in MATERIAL_TYPES:
            choices = ", ".join(MATERIAL_TYPES)
            raise ValueError(f"material {self.name!r}: type must be one of {choices}, got {self.type!r}")
        for attr in ("albedo", "f0", "tint"):
            value = tuple(float(v) for v in getattr(self, attr))
            if len(value) != 3 or not all(np.isfinite(value)) or min(value) < 0:
                raise ValueError(f"material {self.name!r}: {attr} must be 3 finite numbers >= 0, got {value!r}")
            object.__setattr__(self, attr, value)
        if not np.isfinite(self.ior) or self.ior < 1.0:
            raise ValueError(f"material {self.name!r}: ior must be >= 1, got {self.ior!r}")
        if not 0.0 <= float(self.roughness) <= 1.0:
            raise ValueError(f"material {self.name!r}: roughness must be in [0, 1], got {self.roughness!r}")


def default_material(kind: str, name: str | None = None) -> Material:
    """Sensible parameters for a material type (a metal-like mirror/glossy has no diffuse part)."""
    name = name or kind
    if kind == "diffuse":
        return Material(name, "diffuse")
    if kind == "mirror":
        return Material(name, "mirror", albedo=(0.0, 0.0, 0.0), f0=(0.9, 0.9, 0.9), roughness=0.0)
    if kind == "glass":
        return Material(name, "glass", albedo=(1.0, 1.0, 1.0), ior=1.5, tint=(0.6, 0.7, 0.7))
    if kind == "glossy":
        return Material(name, "glossy", albedo=(0.0, 0.0, 0.0), f0=(0.9, 0.9, 0.9), roughness=0.3)
    raise ValueError(f"unknown material type {kind!r}; choose one of {', '.join(MATERIAL_TYPES)}")


@dataclass
class TextureSet:
    """Interchangeable base textures of one surface (the wall switch); any may be ``None``.

    ``radiance`` is an HDR radiance map (linear, unbounded), ``reflectance`` a linear albedo map in
    [0, 1] and ``texture`` a hand-made texture decoded to linear; all ``(H, W, 3) float32``.
    """

    radiance: np.ndarray | None = None
    reflectance: np.ndarray | None = None
    texture: np.ndarray | None = None

    def get(self, mode: str) -> np.ndarray | None:
        """The map of a wall mode (``"radiance"``, ``"reflectance"``, ``"texture"``), falling back to
        the others when that one is missing."""
        order = {"radiance": ("radiance", "reflectance", "texture"),
                 "reflectance": ("reflectance", "texture", "radiance"),
                 "texture": ("texture", "reflectance", "radiance")}[mode]
        for key in order:
            value = getattr(self, key)
            if value is not None:
                return value
        return None


@dataclass
class Part:
    """One triangle mesh drawn with one material.

    Attributes
    ----------
    positions : (N, 3) float32
    normals : (N, 3) float32, unit length
    uvs : (N, 2) float32
    indices : (M, 3) uint32
    material : Material
    texture : (H, W, 3) float32 or None
        Linear base texture (used when ``texture_set`` is None).
    texture_set : str or None
        Name of a :class:`TextureSet` of the scene (the wall switch applies).
    focus : bool
        Whether the camera frames this part (False for a large ground plane).
    """

    name: str
    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    material: Material = field(default_factory=Material)
    texture: np.ndarray | None = None
    texture_set: str | None = None
    focus: bool = True

    def __post_init__(self) -> None:
        # vertex data: relightviewer.validate's dtype and NaN/inf policy, once per array
        self.positions = self._vertices(self.positions, "positions", 3)
        n = len(self.positions)
        self.normals = self._vertices(self.normals, "normals", 3)
        self.uvs = self._vertices(self.uvs, "uvs", 2)
        self.indices = np.ascontiguousarray(self.indices, dtype=np.uint32).reshape(-1, 3)
        if len(self.normals) != n or len(self.uvs) != n:
            raise ValueError(
                f"part {self.name!r}: {n} positions but {len(self.normals)} normals and {len(self.uvs)} uvs"
            )
        if self.indices.size and int(self.indices.max()) >= n:
            raise ValueError(f"part {self.name!r}: face index {int(self.indices.max())} out of range ({n} vertices)")

    def _vertices(self, values, what: str, width: int) -> np.ndarray:
        """``(N, width)`` float32, C-contiguous; InputError (a ValueError) for NaN/inf or non-numbers."""
        arr = check_array(values, f"part {self.name!r} {what}", dtype=np.float32, allow_empty=True)
        return np.ascontiguousarray(arr).reshape(-1, width)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(min (3,), max (3,))`` float64."""
        p = self.positions.astype(np.float64)
        return p.min(axis=0), p.max(axis=0)


@dataclass
class ProbeSource:
    """A light probe of a scene: a file (any layout the probe module reads) or an in-memory array.

    ``image`` is either a lat-long ``(H, 2H, 3) float32`` or a cube ``(6, N, N, 3) float32``;
    :meth:`load` reads the file on first use and caches it.
    """

    name: str
    file: Path | None = None
    time: float | None = None
    image: np.ndarray | None = None
    layout: str | None = None

    def load(self) -> tuple[np.ndarray, str | None]:
        """``(image, layout)``; layout ``None`` means "detect from the shape"."""
        if self.image is None:
            if self.file is None:
                raise ValueError(f"probe {self.name!r} has neither a file nor an image")
            from relightviewer.imageio import read_image

            self.image = read_image(self.file)
        return self.image, self.layout


@dataclass
class Scene:
    """A whole scene (see docs/scene_format.md)."""

    name: str
    parts: list[Part]
    texture_sets: dict[str, TextureSet] = field(default_factory=dict)
    probes: list[ProbeSource] = field(default_factory=list)
    default_probe: str | None = None
    units: str = "m"
    root: Path | None = None
    procedural: bool = False

    def bounds(self, focus_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(min (3,), max (3,))`` float64 of all parts (or of the parts the
        camera frames, ``focus_only``)."""
        parts = [p for p in self.parts if p.focus or not focus_only] or self.parts
        if not parts:
            return np.zeros(3), np.zeros(3)
        lo, hi = zip(*(p.bounds() for p in parts), strict=True)
        return np.min(lo, axis=0), np.max(hi, axis=0)

    def material_types(self) -> set[str]:
        """Material types used by the parts (the shader variants to compile)."""
        return {p.material.type for p in self.parts}

    def probe(self, name: str) -> ProbeSource:
        for p in self.probes:
            if p.name == name:
                return p
        raise KeyError(name)

    def probe_names(self) -> list[str]:
        return [p.name for p in self.probes]
