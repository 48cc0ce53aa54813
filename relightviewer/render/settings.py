"""What the renderer is asked to show: one plain, GL-free settings object.

The GUI edits a :class:`RenderSettings`; :meth:`relightviewer.render.renderer.SceneRenderer.render`
reads it every frame.  Changing exposure, gamma, tone mapper, shading, wall mode or yaw is a
uniform update on the GPU (no re-upload, no recompilation), so the next frame shows it.

This module imports neither moderngl nor numpy, so app-state tests run without a GL context.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

__all__ = [
    "RenderSettings",
    "TONEMAPS",
    "SHADINGS",
    "WALL_MODES",
    "MATERIAL_OVERRIDES",
    "LDR_LEVELS",
    "BACKGROUND_RANGES",
]

#: Tone mappers, in the order a menu lists them.  ``"gamma"`` is the thesis's equation
#: ``LDR = clamp(N·(H·2^exposure)^(1/gamma), 0, N)``; the others map ``x = H·2^exposure`` through
#: a curve into [0, 1] first and then apply the same ``^(1/gamma)`` and ``N`` scaling.  ``"ev"`` is
#: the false-colour exposure view (a colour per stop from mid-grey, :func:`~relightviewer.render.tonemap.false_colour`).
TONEMAPS = ("gamma", "reinhard", "aces", "agx", "ev")

#: ``"physical"``: energy-conserving (albedo·E/π, Fresnel-weighted reflection taken out of the
#: diffuse part).  ``"thesis"``: the thesis's plain additive mix, kept for comparison.
SHADINGS = ("physical", "thesis")

#: Wall-texture switch: radiance map, reflectance map, hand-made texture, or the three side by
#: side in thirds along U (radiance | reflectance | texture).
WALL_MODES = ("radiance", "reflectance", "texture", "compare")

#: ``None`` keeps each part's own material; a name forces every part to that material type.
MATERIAL_OVERRIDES = (None, "diffuse", "mirror", "glass", "glossy")

#: Number of LDR levels N of the thesis's tone-mapping equation (8-bit output).
LDR_LEVELS = 255

#: The allowed ranges of the background and environment controls (the panel's sliders, the
#: ``render`` options of the same names): strength is a linear factor, blur a roughness 0 … 1
#: (the glossy prefiltered level of that roughness), opacity the background's alpha.
BACKGROUND_RANGES = {
    "background_strength": (0.0, 64.0),
    "background_blur": (0.0, 1.0),
    "background_opacity": (0.0, 1.0),
    "env_strength": (0.0, 64.0),
}


@dataclass
class RenderSettings:
    """Per-frame render settings.

    Attributes
    ----------
    exposure : float
        Exposure in stops (``H·2^exposure``); any finite value, e.g. −20 … +20.
    gamma : float
        Display gamma, > 0 (``^(1/gamma)``).
    tonemap : str
        One of :data:`TONEMAPS`.
    shading : str
        One of :data:`SHADINGS`.
    wall_mode : str
        One of :data:`WALL_MODES`; applies to parts that use a texture set.
    env_yaw : float
        Rotation of the environment about +Y, degrees (positive turns the world's +X toward −Z,
        i.e. counter-clockwise seen from above).
    probe : str or None
        Name of the probe to light with (a scene probe or one given to ``set_probe``); ``None``
        keeps the current one.
    show_background : bool
        Draw the environment behind the model (else ``background_color``).
    background_color : tuple of 3 floats
        Linear HDR colour used when the background is hidden.
    material_override : str or None
        One of :data:`MATERIAL_OVERRIDES`.
    thesis_reflection : float
        Weight of the reflection term in ``thesis`` shading for shiny materials (the thesis added
        ``base·diffuse + k·reflection`` with a fixed ``k``).
    show_model : bool
        Draw the model (False shows the probe alone).
    sun_shadows : bool
        The probe's detected sun (always split off and lit as a directional light) casts
        shadows through a shadow map.  On by default: against the path tracer the sun's
        visibility is what a non-convex model under a sunny probe needs (p90 35 % → 4 % on
        house1 under rooitou_park, benchmarks/reference.md) for +11 % frame time on llvmpipe.
    occlusion : bool
        Scale the environment's diffuse light by the model's precomputed occlusion of it, where
        the parts carry one (:meth:`SceneRenderer.set_occlusion
        <relightviewer.render.renderer.SceneRenderer.set_occlusion>`).
    shadow_map_size : int
        Shadow-map resolution in texels (square), a power of two, 256 … 8192.
    shadow_softness : float
        Shadow-edge filter width in shadow-map texels, 0 … 16: up to 1 (the default), one
        hardware-compared 2×2 tap (its bilinear footprint; the cheap ``SHADOW_SINGLE_TAP``
        variant); above 1, four such taps ``softness / 2`` texels from the point along both axes
        (the depth bias grows with it: :func:`relightviewer.render.shadows.shadow_bias`).
    background_strength : float
        Linear factor on the visible background (the environment and its sun disc), 0 … 64; the
        light on the model is not changed.
    background_blur : float
        Blur of the visible background as a roughness 0 … 1: the probe's glossy prefiltered
        levels around it (else its mip chain at ``blur · max_lod``), the sun a normalised lobe.
    background_opacity : float
        Alpha of the background pixels, 0 … 1 (the model's are 1): saved PNGs keep it, so 0 cuts
        the model out; the colour stays as drawn (straight alpha).
    env_strength : float
        Linear factor on the environment's light on the model (diffuse and reflections), 0 … 64;
        a split-off sun is not scaled, so 0 leaves the sun alone.
    """

    exposure: float = 0.0
    gamma: float = 2.2
    tonemap: str = "gamma"
    shading: str = "physical"
    wall_mode: str = "texture"
    env_yaw: float = 0.0
    probe: str | None = None
    show_background: bool = True
    background_color: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))
    material_override: str | None = None
    thesis_reflection: float = 0.5
    show_model: bool = True
    sun_shadows: bool = True
    occlusion: bool = True
    shadow_map_size: int = 2048
    shadow_softness: float = 1.0
    background_strength: float = 1.0
    background_blur: float = 0.0
    background_opacity: float = 1.0
    env_strength: float = 1.0

    def validate(self) -> RenderSettings:
        """Raise ``ValueError`` naming the bad field; returns ``self`` for chaining."""
        if not _finite(self.exposure):
            raise ValueError(f"exposure must be a finite number of stops, got {self.exposure!r}")
        if not _finite(self.gamma) or self.gamma <= 0:
            raise ValueError(f"gamma must be > 0, got {self.gamma!r}")
        for name, allowed in (
            ("tonemap", TONEMAPS),
            ("shading", SHADINGS),
            ("wall_mode", WALL_MODES),
            ("material_override", MATERIAL_OVERRIDES),
        ):
            value = getattr(self, name)
            if value not in allowed:
                choices = ", ".join(str(a) for a in allowed)
                raise ValueError(f"{name} must be one of {choices}; got {value!r}")
        if not _finite(self.env_yaw):
            raise ValueError(f"env_yaw must be a finite angle in degrees, got {self.env_yaw!r}")
        if len(self.background_color) != 3 or not all(_finite(c) for c in self.background_color):
            raise ValueError(f"background_color must be 3 finite numbers, got {self.background_color!r}")
        if not _finite(self.thesis_reflection) or self.thesis_reflection < 0:
            raise ValueError(f"thesis_reflection must be >= 0, got {self.thesis_reflection!r}")
        if self.sun_shadows not in (True, False):
            raise ValueError(f"sun_shadows must be True or False, got {self.sun_shadows!r}")
        if self.occlusion not in (True, False):
            raise ValueError(f"occlusion must be True or False, got {self.occlusion!r}")
        size = self.shadow_map_size
        if isinstance(size, bool) or not isinstance(size, int) or not 256 <= size <= 8192 or size & (size - 1):
            raise ValueError(f"shadow_map_size must be a power of two from 256 to 8192, got {size!r}")
        if not _finite(self.shadow_softness) or not 0 <= self.shadow_softness <= 16:
            raise ValueError(f"shadow_softness must be 0 … 16 shadow-map texels, got {self.shadow_softness!r}")
        for name, (lo, hi) in BACKGROUND_RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not _finite(value) or not lo <= float(value) <= hi:
                raise ValueError(f"{name} must be {lo:g} … {hi:g}, got {value!r}")
        return self

    def copy(self, **changes) -> RenderSettings:
        """A copy with some fields changed (validated)."""
        return replace(self, **changes).validate()

    def to_dict(self) -> dict:
        """Plain-dict form (for saving GUI state)."""
        return asdict(self)


def _finite(x) -> bool:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return False
    return x == x and x not in (float("inf"), float("-inf"))
