"""Per-part materials in the panel: choose a part, change its type and parameters, presets (GL-free).

:class:`PartMaterials` holds what the material controls edit (the selected part, the materials
the scene was opened with, the last parameters per part and type) and applies an edit through
the backend (``set_part_material``, which compiles the shader variant first: a failure leaves the
part as it was).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from relightviewer.errors import InputError

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["PartMaterials", "MATERIAL_PARAMS", "MATERIAL_PARAM_RANGES", "MATERIAL_PRESETS"]

#: The parameters each material type's shader reads (:class:`relightviewer.scene.Material`):
#: every type multiplies the base texture by ``albedo``; mirror and glossy reflect with Schlick
#: Fresnel from ``f0``, glossy blurs by ``roughness``; glass reflects with dielectric Fresnel from
#: ``ior`` and shows the interior through ``tint``.
MATERIAL_PARAMS = {
    "diffuse": ("albedo",),
    "glass": ("albedo", "ior", "tint"),
    "mirror": ("albedo", "f0"),
    "glossy": ("albedo", "f0", "roughness"),
}

#: Panel ranges of the material parameters (colours per channel).  Albedo, f0 and tint ≤ 1 keep
#: the surface energy-conserving (no brighter than its environment, the white-furnace test).
MATERIAL_PARAM_RANGES = {"albedo": (0.0, 1.0), "f0": (0.0, 1.0), "tint": (0.0, 1.0), "ior": (1.0, 3.0),
                         "roughness": (0.0, 1.0)}  # fmt: skip

#: Named starting points for a part (the panel's preset list): ``name -> (type, parameters)``.
#: Metal f0 values are the usual linear reflectances at normal incidence (iron/steel ≈ 0.56,
#: aluminium ≈ 0.91, copper ≈ (0.95, 0.64, 0.54)); metals have no diffuse part (albedo 0).
MATERIAL_PRESETS: dict[str, tuple[str, dict]] = {
    "painted wood (white)": ("diffuse", {"albedo": (0.80, 0.78, 0.72)}),
    "painted wood (green)": ("diffuse", {"albedo": (0.10, 0.30, 0.12)}),
    "bare texture": ("diffuse", {"albedo": (1.0, 1.0, 1.0)}),
    "window glass": ("glass", {"albedo": (1.0, 1.0, 1.0), "ior": 1.52, "tint": (0.6, 0.7, 0.7)}),
    "clear glass": ("glass", {"albedo": (1.0, 1.0, 1.0), "ior": 1.5, "tint": (0.9, 0.95, 0.95)}),
    "exposed metal (steel)": ("glossy", {"albedo": (0.0, 0.0, 0.0), "f0": (0.56, 0.57, 0.58), "roughness": 0.35}),
    "weathered copper": ("glossy", {"albedo": (0.0, 0.0, 0.0), "f0": (0.95, 0.64, 0.54), "roughness": 0.5}),
    "aluminium": ("glossy", {"albedo": (0.0, 0.0, 0.0), "f0": (0.91, 0.92, 0.92), "roughness": 0.2}),
    "polished metal (mirror)": ("mirror", {"albedo": (0.0, 0.0, 0.0), "f0": (0.9, 0.9, 0.9)}),
}



def _clamp(value: float, lo: float, hi: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"not a finite number: {value!r}")
    return min(max(value, lo), hi)


class PartMaterials:
    """The material controls of one :class:`~relightviewer.gui.state.AppState`."""

    def __init__(self, app: AppState) -> None:
        self.app = app
        #: the part whose material the panel edits, and the materials the scene was loaded with
        self.selected_part = 0
        self._loaded_materials: list = []
        #: per part and type, the last parameters used (switching type back restores them)
        self._type_memory: dict[tuple[int, str], Any] = {}
        self.remember_loaded()

    def remember_loaded(self) -> None:
        self._loaded_materials = [m for _, m in self.parts()]
        self._type_memory = {}
        self.selected_part = min(self.selected_part, max(len(self._loaded_materials) - 1, 0))

    def parts(self) -> list[tuple[str, Any]]:
        """``[(part name, Material), ...]`` of the scene, in draw order."""
        return list(self.app.backend.part_materials())

    def _part(self, index: int) -> tuple[int, str, Any]:
        parts = self.parts()
        if not parts:
            raise InputError("this scene has no parts whose materials can be edited")
        try:
            i = int(index)
        except (TypeError, ValueError):
            raise InputError(f"part must be an index, got {index!r}") from None
        if not 0 <= i < len(parts):
            raise InputError(f"no part {i}; the scene has {len(parts)} (0 … {len(parts) - 1})")
        return i, parts[i][0], parts[i][1]

    def select_part(self, index: int) -> None:
        """Choose the part the material controls edit."""
        self.selected_part = self._part(index)[0]

    def _apply_material(self, index: int, material) -> None:
        self.app.backend.set_part_material(index, material)  # raises and leaves the part on failure
        self._type_memory[(index, material.type)] = material
        self.app.changed()

    def set_part_material(self, index: int, kind: str | None = None, **params) -> None:
        """Give part ``index`` a material of type ``kind`` (default: its current type) with
        ``params`` (``albedo``, ``f0``, ``tint`` as 3 numbers; ``ior``, ``roughness``) changed,
        each clamped to :data:`MATERIAL_PARAM_RANGES`; applied at once (the next frame shows it).

        Parameters not given come from the part's current material when the type stays, else
        from the last parameters this part had with that type, else from the type's defaults
        (:func:`relightviewer.scene.default_material`).  Raises :class:`InputError` for an
        unknown type or parameter, or a value that is not a finite number.
        """
        from relightviewer.scene import MATERIAL_TYPES, Material, default_material

        i, name, current = self._part(index)
        kind = current.type if kind is None else kind
        if kind not in MATERIAL_TYPES:
            raise InputError(f"material type must be one of {', '.join(MATERIAL_TYPES)}; got {kind!r}")
        unknown = set(params) - set(MATERIAL_PARAM_RANGES)
        if unknown:
            raise InputError(f"unknown material parameter(s) {sorted(unknown)}; use {', '.join(MATERIAL_PARAM_RANGES)}")
        if kind == current.type:
            base = current
        else:
            base = self._type_memory.get((i, kind)) or default_material(kind)
        values = {k: getattr(base, k) for k in MATERIAL_PARAM_RANGES}
        for key, value in params.items():
            lo, hi = MATERIAL_PARAM_RANGES[key]
            if key in ("albedo", "f0", "tint"):
                try:
                    v = tuple(value)
                except TypeError:
                    v = (value,) * 3
                if len(v) != 3:
                    raise InputError(f"{key} needs 3 numbers (linear RGB), got {value!r}")
                values[key] = tuple(_clamp(c, lo, hi) for c in v)
            else:
                values[key] = _clamp(value, lo, hi)
        if kind == current.type and all(values[k] == getattr(current, k) for k in values):
            return
        # an edited part gets its own material, named after the part (what "Save scene" writes)
        try:
            material = Material(name, kind, **values)
        except ValueError as exc:
            raise InputError(f"part {name!r}: {exc}") from exc
        self._apply_material(i, material)

    def set_part_param(self, index: int, param: str, value) -> None:
        """One parameter of part ``index``'s material (the panel's sliders, the test hook)."""
        self.set_part_material(index, None, **{param: value})

    def set_part_type(self, index: int, kind: str) -> None:
        """Switch part ``index`` to another material type (see :meth:`set_part_material`)."""
        self.set_part_material(index, kind)

    def apply_preset(self, index: int, preset: str) -> None:
        """Give part ``index`` one of :data:`MATERIAL_PRESETS` (painted wood, glass, metals)."""
        if preset not in MATERIAL_PRESETS:
            raise InputError(f"no material preset {preset!r}; choose one of {', '.join(MATERIAL_PRESETS)}")
        kind, params = MATERIAL_PRESETS[preset]
        self.app.set_material(None)  # show the parts' own materials
        self.set_part_material(index, kind, **params)

    def reset_part_material(self, index: int) -> None:
        """Back to the material the part had when the scene was opened."""
        i, _, current = self._part(index)
        if i < len(self._loaded_materials) and self._loaded_materials[i] != current:
            self._apply_material(i, self._loaded_materials[i])

    def part_edited(self, index: int) -> bool:
        """Whether part ``index`` differs from the scene as opened."""
        parts = self.parts()
        return 0 <= index < len(parts) and index < len(self._loaded_materials) and \
            parts[index][1] != self._loaded_materials[index]  # fmt: skip
