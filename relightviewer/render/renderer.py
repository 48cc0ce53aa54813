"""The scene renderer (moderngl): draws a scene lit by a :class:`~relightviewer.lighting.session.FrameLighting`.

The renderer holds GPU resources and draws; it decides nothing about lighting.  What a frame is
lit with — which probe or blend, the SH irradiance, the sun and whether it casts shadows — is
resolved by the GL-free :class:`~relightviewer.lighting.session.LightingSession` into one
immutable value that :meth:`SceneRenderer.render` takes.  The renderer uploads each
:class:`~relightviewer.lighting.session.Environment` cube the first time a frame uses it
(RGBA32F, mip-mapped) and frees it once no session holds that environment any more.

A frame is one pass with two colour attachments (``shaders/include/output.glsl``): a float32
``RGBA32F`` HDR target (``RGB32F`` on software GL; never float16: a sun is brighter than
65504) and an 8-bit target with the same pixel tone-mapped.  The model is drawn first (one
shader variant per material type, ``shaders/model.glsl``; each part's front faces first,
:mod:`relightviewer.render.faces`), then the environment cube map as background at the far plane
(:mod:`relightviewer.render.background`: depth test ``<=`` so covered pixels are skipped;
strength, blur and opacity of ``RenderSettings``).  The 8-bit frame
is blitted into the caller's framebuffer (the GUI draws ImGui over it) or read back.

Exposure, gamma and tone mapper are uniforms; when only they changed since the last frame,
:meth:`SceneRenderer.render` skips the scene and runs one full-screen tone-mapping pass over the
kept HDR target (``shaders/tonemap.glsl``): no uploads, a fraction of a millisecond of CPU.

Sun light (``FrameLighting.sun``): the diffuse part is lit by the SH of the sun-free remainder
plus ``max(0, n·s) · E_sun · visibility``; mirror and glass reflect the remainder plus the
(shadowed) disc, glossy materials get a GGX highlight; the background shows the remainder with
the disc drawn back at its radiance ``E_sun / Ω_sun``.  With ``FrameLighting.shadows`` the
visibility is a 2048² shadow map (:mod:`relightviewer.render.shadows`: orthographic fit to the
casters, one hardware-compared 2×2 tap — four for ``shadow_softness`` > 1 —, slope-scaled polygon
offset + a normal offset scaled by the texel and the filter's reach), re-rendered only when the sun's
world direction, the scene, the casters or the map size changed.

Frame time on llvmpipe (issue 7: ≤ 33 ms at 1080p): flat-shaded parts evaluate SH and shadow
coordinates per vertex (``SH_PER_VERTEX``), textures and cubes are RGBA32F, the background reads
level 0 through a ``LINEAR`` sampler, tone mapping is fused into the scene pass, depth-only clear,
background after the model, variants instead of branches — each measured in benchmarks/render.md.

Example
-------
>>> import moderngl                                                 # doctest: +SKIP
>>> from relightviewer.lighting.session import LightingSession
>>> from relightviewer.render import OrbitCamera, RenderSettings
>>> from relightviewer.scene import default_scene
>>> ctx = moderngl.create_context(standalone=True, backend="egl")  # doctest: +SKIP
>>> scene, light = default_scene(), LightingSession()
>>> light.set_scene(scene)                                          # doctest: +SKIP
>>> r = SceneRenderer(ctx); r.set_scene(scene)                      # doctest: +SKIP
>>> cam = OrbitCamera(); cam.frame(*scene.bounds(focus_only=True))  # doctest: +SKIP
>>> r.render(cam, RenderSettings(exposure=-1), 640, 360, light.resolve())  # doctest: +SKIP
>>> hdr, ldr = r.read_hdr(), r.read_ldr()                           # doctest: +SKIP
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from relightviewer.diffuse.sun import SunInfo
from relightviewer.errors import InputError
from relightviewer.lighting.probes import yaw_matrix
from relightviewer.render.background import DisplayBackground, draw_background
from relightviewer.render.camera import OrbitCamera
from relightviewer.render.environments import EnvironmentCache
from relightviewer.render.faces import FaceOrder, sun_taps
from relightviewer.render.meshes import GpuPart, upload_part, with_occlusion
from relightviewer.render.programs import ProgramCache, ShaderCompileError
from relightviewer.render.settings import RenderSettings
from relightviewer.render.shadows import POLYGON_OFFSET as SHADOW_POLYGON_OFFSET
from relightviewer.render.shadows import SunProjection, caster_bounds, fit_sun_projection, shadow_bias, shadow_casters
from relightviewer.render.shadows import single_tap as one_tap
from relightviewer.render.targets import FrameTargets, HdrOnDemand, tonemap_array
from relightviewer.render.textures import TextureCache
from relightviewer.scene.model import MATERIAL_TYPES, Material, Scene, default_material

__all__ = ["SceneRenderer", "ShaderCompileError", "SHADOW_POLYGON_OFFSET"]

_UNIT_ENV, _UNIT_TEX0, _UNIT_TEX1, _UNIT_TEX2, _UNIT_HDR = 0, 1, 2, 3, 4
_UNIT_GLOSSY = 5  # and 6
_UNIT_ENV_B, _UNIT_SHADOW = 7, 8
_UNIT_IRRADIANCE, _UNIT_IRRADIANCE_B, _UNIT_ATLAS = 9, 10, 11


class SceneRenderer:
    """Draws a :class:`~relightviewer.scene.model.Scene` into float32 + 8-bit targets.

    Parameters
    ----------
    ctx : moderngl.Context
        A GL 3.3+ core context (a window's, or ``moderngl.create_context(standalone=True, backend="egl")``).
    """

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        renderer_name = str(ctx.info.get("GL_RENDERER", "")).lower()
        #: True on a software rasteriser (Mesa llvmpipe/softpipe, SwiftShader): base textures then
        #: use bilinear filtering within the nearest mip level (≈30 % cheaper than trilinear on
        #: llvmpipe) and no anisotropic filtering; on a GPU trilinear + 8× anisotropic.
        self.software_gl = any(k in renderer_name for k in ("llvmpipe", "softpipe", "swiftshader"))
        self.texture_min_filter = moderngl.LINEAR_MIPMAP_NEAREST if self.software_gl else moderngl.LINEAR_MIPMAP_LINEAR
        self.anisotropy = 1.0 if self.software_gl else 8.0
        self._lod0_sampler = ctx.sampler(filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False,
                                         repeat_y=False, repeat_z=False)  # fmt: skip
        self.scene: Scene | None = None
        #: Counters of GPU work done outside a plain frame (benchmarks, tests).
        self.stats = {"probe_uploads": 0, "shadow_passes": 0}
        self.programs = ProgramCache(ctx)
        self.targets = FrameTargets(ctx, hdr_alpha=not self.software_gl)
        self._parts: list[GpuPart] = []
        self._occlusion_key: str | None = None
        self.textures = TextureCache(ctx, min_filter=self.texture_min_filter, anisotropy=self.anisotropy)
        self.environments = EnvironmentCache(ctx, self.stats)
        self._hdr_key = None
        self._ldr_key = None
        self._last_settings = RenderSettings()
        #: HDR target left unwritten while only the camera moves (render()), drawn when read
        self.hdr_on_demand = HdrOnDemand()
        self.display_background = DisplayBackground(ctx)  # camera-only frames' tone-mapped background
        self.programs.fullscreen("background.glsl", "gamma")
        self.programs.fullscreen("tonemap.glsl", "gamma")
        self._copy, self._copy_vao = self.programs.fullscreen("copy.glsl", None)
        self._scene_version = 0
        self._shadow_tex = self._shadow_fbo = None
        self._shadow_key = None
        self._casters: tuple = (None, ())
        self._face_order = FaceOrder()
        self._shadow_proj: SunProjection | None = None
        #: What the last frame lit with (status line, tests): the environments' names, the blend
        #: weight, whether a directional sun and a shadow map were used.
        self.last_lighting: dict = {}
        #: Names of the parts drawn into the last shadow map.
        self.shadow_casters: tuple[str, ...] = ()

    # -- programs ----------------------------------------------------------------------------
    def model_program(self, material_type: str, tonemap: str = "gamma", compare: bool = False,
                      **variant) -> moderngl.Program:  # fmt: skip
        """The compiled ``model.glsl`` variant (:meth:`relightviewer.render.programs.ProgramCache.model`)."""
        return self.programs.model(material_type, tonemap, compare, **variant)

    @property
    def compiled_defines(self) -> set[tuple[str, tuple]]:
        return self.programs.compiled_defines

    @property
    def compiled_variants(self) -> set[str]:
        return self.programs.compiled_variants

    # -- scene -------------------------------------------------------------------------------
    def set_scene(self, scene: Scene) -> None:
        """Upload a scene's meshes (replacing the previous scene) and compile the shader variants
        of the material types it uses; base textures are uploaded when a frame first needs them.
        (The scene's probes are the lighting session's: ``LightingSession.set_scene``.)"""
        self._release_scene()
        self.scene = scene
        self._parts = [upload_part(self.ctx, part) for part in scene.parts]
        self._occlusion_key = None
        for kind, flat in sorted({(gp.part.material.type, gp.flat) for gp in self._parts}):
            self.model_program(kind, self._last_settings.tonemap, flat=flat)
        self._scene_version += 1
        self._shadow_key = None
        self.invalidate()

    def set_occlusion(self, occlusion) -> bool:
        """Draw the parts with a :class:`~relightviewer.lighting.occlusion.SceneOcclusion` of
        these very meshes (``None``: without); one of other meshes is ignored.  Returns whether
        it applies (drawn while ``RenderSettings.occlusion``)."""
        if self.scene is None:
            return False
        self._parts, key = with_occlusion(self.ctx, self._parts, occlusion, self._occlusion_key)
        if key != self._occlusion_key:
            self._occlusion_key, self._shadow_key = key, None
            self.invalidate()
        return key is not None

    @property
    def occlusion_key(self) -> str | None:
        """The mesh digest of the occlusion the parts are drawn with (``None``: without)."""
        return self._occlusion_key

    def material_types_in_use(self) -> set[str]:
        """Material types the current scene's parts use (before ``RenderSettings.material_override``)."""
        return set() if self.scene is None else self.scene.material_types()

    def set_part_material(self, part: int | str, material: Material) -> None:
        """Give one part of the current scene a new material (an index into ``scene.parts`` or a
        part name).  Its shader variant is compiled first, so a failure leaves the part as it was."""
        if self.scene is None:
            raise RuntimeError("no scene")
        parts = self.scene.parts
        if isinstance(part, str):
            index = next((i for i, p in enumerate(parts) if p.name == part), None)
            if index is None:
                raise InputError(f"no part named {part!r}; parts: {', '.join(p.name for p in parts)}")
        elif isinstance(part, (int, np.integer)) and not isinstance(part, bool):
            index = int(part)
            if not 0 <= index < len(parts):
                raise InputError(f"part index {index} out of range: the scene has {len(parts)} parts")
        else:
            raise InputError(f"a part is an index or a name, got {type(part).__name__}")
        if not isinstance(material, Material):
            raise InputError(f"a material must be a relightviewer.scene.Material, got {type(material).__name__}")
        if material.type not in MATERIAL_TYPES:
            raise InputError(f"material {material.name!r}: unknown type {material.type!r}; "
                             f"types: {', '.join(MATERIAL_TYPES)}")  # fmt: skip
        self.model_program(material.type, self._last_settings.tonemap, flat=self._parts[index].flat,
                           occlusion=self._parts[index].occlusion)  # fmt: skip
        parts[index].material = material
        self.invalidate()

    def invalidate(self, textures: bool = False) -> None:
        """Force the next :meth:`render` to redraw the scene (after editing the scene in place);
        ``textures=True`` also uploads the base textures again from the scene's arrays."""
        self._hdr_key = None
        self._ldr_key = None
        self._casters = (None, ())
        if textures:
            self.textures.clear()

    def set_wall_texture(self, slot: str, image: np.ndarray) -> None:
        """Replace one map of every texture set (``"radiance"``, ``"reflectance"`` or
        ``"texture"``) by a linear ``(H, W, 3)`` image; a scene without texture sets gets it as
        every part's base texture (``"texture"`` only)."""
        if self.scene is None:
            raise RuntimeError("no scene")
        if slot not in ("radiance", "reflectance", "texture"):
            raise ValueError(f"slot must be radiance, reflectance or texture, got {slot!r}")
        from relightviewer.validate import check_image

        image = np.ascontiguousarray(check_image(image, "the texture"))
        if self.scene.texture_sets:
            for ts in self.scene.texture_sets.values():
                setattr(ts, slot, image)
        elif slot == "texture":
            for part in self.scene.parts:
                part.texture = image
        else:
            raise InputError(f"this model has no wall texture set, so it has no {slot} map to replace")
        self.invalidate(textures=True)

    def _release_scene(self) -> None:
        for gp in self._parts:
            gp.release()
        self._parts = []
        self.invalidate(textures=True)
        self.scene = None

    # -- targets -----------------------------------------------------------------------------
    @property
    def size(self) -> tuple[int, int] | None:
        """``(width, height)`` of the current render targets."""
        return self.targets.size

    @property
    def hdr_texture(self) -> moderngl.Texture | None:
        """The float32 HDR colour texture of the last frame (linear; RGBA32F, RGB32F on software GL)."""
        return self.targets.hdr_tex

    # -- drawing -----------------------------------------------------------------------------
    def _frame_key(self, camera: OrbitCamera, s: RenderSettings, width: int, height: int, lighting) -> tuple:
        """``(camera, everything else)``: what a frame depends on, the camera apart
        (:meth:`HdrOnDemand.skip` compares the rest)."""
        return (camera.azimuth, camera.elevation, camera.distance, tuple(camera.target), camera.fov_y), (
            width, height, self._scene_version, lighting.key,
            s.shading, s.wall_mode, s.env_yaw, s.show_background, tuple(s.background_color),
            s.material_override, s.thesis_reflection, s.show_model, s.shadow_map_size, s.shadow_softness,
            s.occlusion, self._occlusion_key, s.background_strength, s.background_blur, s.background_opacity,
            s.env_strength,
        )  # fmt: skip

    def render_hdr(self, camera: OrbitCamera, settings: RenderSettings, width: int, height: int,
                   lighting, hdr: bool = True, pixel: tuple[int, int] | None = None) -> moderngl.Texture:  # fmt: skip
        """Draw the scene lit by ``lighting`` (a :class:`~relightviewer.lighting.session.FrameLighting`)
        into the float32 HDR target and its tone-mapped 8-bit twin; returns the HDR texture.
        Skipped (the previous frame kept) when nothing but tone-mapping settings changed;
        :attr:`last_lighting` records what the frame used.  ``hdr=False`` (:meth:`render`): the
        HDR target may be left unwritten (:attr:`hdr_on_demand`); ``pixel``: only that pixel (GL
        window coordinates) is drawn, HDR included."""
        settings.validate()
        t = self.targets
        if t.ensure(width, height):
            self._hdr_key = self._ldr_key = None
        key = self._frame_key(camera, settings, width, height, lighting)
        demand = self.hdr_on_demand
        if demand.kept(key, self._hdr_key, hdr):
            return t.hdr_tex
        write_hdr = hdr or pixel is not None or not demand.skip(key, self._hdr_key)
        ctx = self.ctx
        env_a = self.environments.get(lighting.environment)
        env_b = self.environments.get(lighting.environment_b) if lighting.environment_b is not None else None
        irr = [self.environments.get(e) for e in (lighting.irradiance, lighting.irradiance_b) if e is not None]
        env_rot = yaw_matrix(settings.env_yaw)
        sun_world = None
        if lighting.sun is not None:
            d = np.asarray(lighting.sun.direction, dtype=np.float64)
            sun_world = env_rot.T.astype(np.float64) @ (d / np.linalg.norm(d))  # probe -> world
        shadows = lighting.shadows and lighting.sun is not None and settings.show_model and bool(self._parts)
        if shadows:
            self._shadow_pass(sun_world, settings.shadow_map_size, settings.material_override)
        t.hdr_fbo.use()
        ctx.viewport = (0, 0, width, height)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        # depth only: the background pass writes every pixel the model leaves (clearing two
        # 1080p colour targets costs more on llvmpipe than drawing the background)
        self.programs.ldr_only = not write_hdr  # no HDR: the 8-bit target alone, LDR_ONLY program variants
        t.begin(write_hdr, pixel)
        env_a.cube.use(_UNIT_ENV)
        if env_b is not None:
            env_b.cube.use(_UNIT_ENV_B)
        for unit, gpu in zip((_UNIT_IRRADIANCE, _UNIT_IRRADIANCE_B), irr):  # the diffuse cube(s), DIFFUSE_CUBE
            gpu.cube.use(unit)
        names = (lighting.environment.name,) + ((lighting.environment_b.name,) if env_b is not None else ())
        self.last_lighting = {"probes": names, "weight": lighting.weight, "sun": lighting.sun is not None,
                              "shadows": shadows, "diffuse_model": lighting.diffuse_model,
                              "sh_error": lighting.sh_error, "description": lighting.describe()}  # fmt: skip
        aspect = width / height
        if settings.show_model and self._parts:
            self._draw_parts(camera, settings, env_rot, lighting, env_a, env_b, aspect, sun_world, shadows)
        shown = draw_background(self, camera, settings, env_rot, lighting, env_a, env_b, aspect, sun_world,
                                (_UNIT_ENV, _UNIT_ENV_B, _UNIT_GLOSSY), display=not write_hdr)  # fmt: skip
        ctx.disable(moderngl.DEPTH_TEST)
        self.programs.ldr_only = False
        t.hdr_fbo.scissor = None
        if pixel is None:
            self._hdr_key = key
            self._ldr_key = self._tonemap_key(settings)
            demand.drawn(write_hdr, camera, settings, width, height, lighting, approximate=shown)
        return t.hdr_tex

    @staticmethod
    def _set_sun(u, sun: SunInfo, sun_world: np.ndarray) -> None:
        e = np.asarray(sun.irradiance, dtype=np.float64)
        omega = max(float(sun.solid_angle), 1e-12)
        u.set("u_sun_dir", tuple(float(v) for v in sun_world))
        u.set("u_sun_e", tuple(float(v) for v in e))
        u.set("u_sun_l", tuple(float(v) for v in e / omega))
        u.set("u_sun_cos_radius", float(math.cos(float(sun.angular_radius))))

    def _shadow_pass(self, sun_world: np.ndarray, size: int, override: str | None) -> None:
        """Render the scene's depth from the sun into the shadow map (skipped when the sun, the
        scene, the casting parts (:func:`relightviewer.render.shadows.shadow_casters`) and the map
        size are those of the kept map)."""
        pre = (self._scene_version, self._occlusion_key, tuple(np.round(sun_world, 9)), override,
               tuple(gp.part.material.type for gp in self._parts))
        if self._casters[0] != pre:  # the casters of a sun and scene once, not per frame (~2 ms of CPU)
            self._casters = (pre, shadow_casters([gp.part for gp in self._parts], [gp.bounds for gp in self._parts],
                                                 self.scene.bounds(), sun_world, override))  # fmt: skip
        casters = self._casters[1]
        key = (self._scene_version, tuple(np.round(sun_world, 9)), size, casters)
        if key == self._shadow_key:
            return
        ctx = self.ctx
        if self._shadow_tex is None or self._shadow_tex.size != (size, size):
            if self._shadow_fbo is not None:
                self._shadow_fbo.release()
                self._shadow_tex.release()
            self._shadow_tex = ctx.depth_texture((size, size))
            self._shadow_tex.compare_func = "<="
            self._shadow_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._shadow_tex.repeat_x = self._shadow_tex.repeat_y = False
            self._shadow_fbo = ctx.framebuffer(depth_attachment=self._shadow_tex)
        focus = caster_bounds([gp.part for gp in self._parts], casters, self.scene.bounds())
        self._shadow_proj = fit_sun_projection(sun_world, self.scene.bounds(), focus, size)
        prog = self.programs.program("shadow_depth.glsl")
        self.programs.uniforms(prog).write("u_light_view_proj", OrbitCamera.gl_bytes(self._shadow_proj.light_view_proj))
        self._shadow_fbo.use()
        ctx.viewport = (0, 0, size, size)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        self._shadow_fbo.clear(depth=1.0)
        ctx.polygon_offset = SHADOW_POLYGON_OFFSET
        try:
            for i in casters:
                self._parts[i].vao(ctx, prog).render(moderngl.TRIANGLES)
        finally:
            ctx.polygon_offset = (0.0, 0.0)
        self._shadow_key = key
        self.shadow_casters = tuple(self._parts[i].part.name for i in casters)
        self.stats["shadow_passes"] += 1

    def _draw_parts(self, camera, settings, env_rot, lighting, env_a, env_b, aspect: float, sun_world,
                    shadows: bool) -> None:  # fmt: skip
        vp = camera.gl_bytes(camera.view_projection(aspect))
        eye = tuple(float(v) for v in camera.eye())
        rot = np.ascontiguousarray(env_rot.T).tobytes()
        sh = [tuple(float(v) for v in row) for row in lighting.irradiance_sh]
        diffuse_cube = lighting.irradiance is not None
        occluded = settings.occlusion and any(gp.occlusion for gp in self._parts)
        if shadows:
            self._shadow_tex.use(_UNIT_SHADOW)
            shadow_matrix = OrbitCamera.gl_bytes(self._shadow_proj.texture_matrix)
        frame = (vp, eye, rot, sh, diffuse_cube, occluded, shadow_matrix if shadows else None)
        if occluded:
            for gp in self._parts:
                if gp.occlusion:
                    gp.update_occlusion(lighting, env_rot)
        size = self._shadow_tex.size[0] if shadows else 0
        taps = sun_taps(self._parts, settings, sun_world, eye, self._shadow_proj, size) if shadows else None
        self._face_order.apply(self._parts, eye, taps)  # front faces first, taps where needed (render.faces)
        for gp in self._parts:
            for first, count, tap in self._face_order.draws(gp, shadows):
                self._draw_part(gp, settings, lighting, (env_a, env_b), sun_world, tap, frame, first, count)

    def _draw_part(self, gp, settings, lighting, envs, sun_world, shadows: bool, frame: tuple, first=0, count=-1):
        """One part's draw call (``count`` indices from ``first``) with the frame's values (:meth:`_draw_parts`)."""
        vp, eye, rot, sh, diffuse_cube, occluded, shadow_matrix = frame
        (env_a, env_b), blend, sun = envs, envs[1] is not None, lighting.sun is not None
        part = gp.part
        material = part.material
        if settings.material_override is not None and settings.material_override != material.type:
            material = default_material(settings.material_override)
        compare = settings.wall_mode == "compare" and part.texture_set is not None
        prog = self.model_program(material.type, settings.tonemap, compare, env_blend=blend, sun=sun,
                                  shadows=shadows, single_tap=one_tap(settings.shadow_softness), flat=gp.flat,
                                  diffuse_cube=diffuse_cube, occlusion=occluded and gp.occlusion)  # fmt: skip
        u = self.programs.uniforms(prog)
        u.write("u_view_proj", vp)
        u.write("u_env_rot", rot)
        u.set("u_eye", eye)
        u.set("u_sh_irradiance", sh)
        u.set("u_shading", 0 if settings.shading == "physical" else 1)
        u.set("u_thesis_k", float(settings.thesis_reflection))
        u.set("u_env_strength", float(settings.env_strength))
        u.set("u_albedo", material.albedo)
        u.set("u_f0", material.f0)
        u.set("u_ior", float(material.ior))
        u.set("u_tint", material.tint)
        u.set("u_roughness", float(material.roughness))
        u.set("u_env", _UNIT_ENV)
        if blend:
            u.set("u_env_b", _UNIT_ENV_B)
            u.set("u_env_mix", float(lighting.weight))
        if diffuse_cube:
            u.set("u_irradiance", _UNIT_IRRADIANCE)
            if blend:
                u.set("u_irradiance_b", _UNIT_IRRADIANCE_B)
                u.set("u_irradiance_mix", float(lighting.weight))
        if sun:
            self._set_sun(u, lighting.sun, sun_world)
        if shadows:
            u.set("u_shadow_map", _UNIT_SHADOW)
            u.write("u_shadow_matrix", shadow_matrix)
            u.set("u_shadow_texel", 1.0 / self._shadow_tex.size[0])
            u.set("u_shadow_radius", 0.5 * float(settings.shadow_softness))
            u.set("u_shadow_normal_offset", tuple(c * self._shadow_proj.texel_world
                                                  for c in shadow_bias(settings.shadow_softness).normal_offset))
        if material.type == "glossy":
            lo, hi, mix, lod = env_a.glossy_levels(material.roughness)
            if blend:  # both probes' box-filtered mip chains
                lo = hi = env_a.cube
                mix, lod = 0.0, float(material.roughness) * min(env_a.max_lod, env_b.max_lod)
            lo.use(_UNIT_GLOSSY)
            hi.use(_UNIT_GLOSSY + 1)
            u.set("u_glossy_lo", _UNIT_GLOSSY)
            u.set("u_glossy_hi", _UNIT_GLOSSY + 1)
            u.set("u_glossy_mix", mix)
            u.set("u_glossy_lod", lod)
        texs = self.textures.for_part(self.scene, part, settings.wall_mode)
        for unit, tex, uname in zip((_UNIT_TEX0, _UNIT_TEX1, _UNIT_TEX2), texs, ("u_tex0", "u_tex1", "u_tex2"),
                                    strict=True):  # fmt: skip
            tex.texture.use(unit)
            u.set(uname, unit)
        scales = u.member("u_tex_scale")
        if scales is not None:  # the compiler may trim the array to the entries a variant reads
            values = [(t.scale,) * 3 for t in texs]
            scales.value = values[0] if scales.array_length == 1 else values[: scales.array_length]
        self._set_tonemap(u, settings)
        if occluded and gp.atlas is not None:  # its open shares from its share atlas (render.share_atlas)
            u.set("u_share_atlas", gp.atlas.use(_UNIT_ATLAS))
        gp.vao(self.ctx, prog).render(moderngl.TRIANGLES, vertices=count, first=first)

    # -- tone mapping ------------------------------------------------------------------------
    @staticmethod
    def _set_tonemap(u, settings: RenderSettings) -> None:
        # the 8-bit targets store LDR / N (N = LDR_LEVELS); 2^E and 1/gamma once per frame
        with np.errstate(over="ignore"):  # a huge exposure is +inf, as exp2 on the GPU
            scale = float(np.exp2(np.float32(settings.exposure)))
        u.set("u_exposure_scale", scale)
        u.set("u_inv_gamma", float(1.0 / float(settings.gamma)))

    def _tonemap_pass(self, source: moderngl.Texture, settings: RenderSettings, fbo, viewport) -> None:
        ctx = self.ctx
        keep_alpha = fbo is self.targets.ldr_fbo and not self.targets.hdr_alpha  # RGB32F: alpha in the 8-bit target
        fbo.color_mask = (True, True, True, not keep_alpha)
        fbo.use()
        ctx.viewport = viewport
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        source.use(_UNIT_HDR)
        tm, tm_vao = self.programs.fullscreen("tonemap.glsl", settings.tonemap)
        u = self.programs.uniforms(tm)
        u.set("u_hdr", _UNIT_HDR)
        u.set("u_offset", (int(viewport[0]), int(viewport[1])))
        self._set_tonemap(u, settings)
        tm_vao.render(moderngl.TRIANGLES, vertices=3)
        fbo.color_mask = (True, True, True, True)

    @staticmethod
    def _tonemap_key(s: RenderSettings) -> tuple:
        return (s.exposure, s.gamma, s.tonemap)

    def render(self, camera: OrbitCamera, settings: RenderSettings, width: int, height: int, lighting,
               fbo: moderngl.Framebuffer | None = None,
               viewport: tuple[int, int, int, int] | None = None) -> moderngl.Framebuffer:  # fmt: skip
        """Draw a frame of ``width`` × ``height`` pixels lit by ``lighting``
        (a :class:`~relightviewer.lighting.session.FrameLighting`).

        The scene is redrawn only when something besides exposure/gamma/tone mapper changed;
        otherwise the kept HDR frame is tone-mapped again.  With ``fbo`` the 8-bit frame is then
        copied into it at ``viewport`` (``(x, y, width, height)`` in GL window coordinates,
        origin bottom-left; default ``(0, 0, width, height)``, a plain blit) and ``fbo`` is left
        bound with that viewport, ready for ImGui to draw over.  Returns the framebuffer holding
        the frame (``fbo``, or the internal 8-bit one).  Leaves depth test, blending and culling
        disabled.
        """
        self.render_hdr(camera, settings, width, height, lighting, hdr=False)
        self._last_settings = settings.copy()
        key = self._tonemap_key(settings)
        t = self.targets
        if self._ldr_key != key and not self.hdr_on_demand.valid:  # the HDR frame first (tone-mapped with it)
            self.render_hdr(camera, settings, width, height, lighting)
        if self._ldr_key != key:
            self._tonemap_pass(t.hdr_tex, settings, t.ldr_fbo, (0, 0, width, height))
            self._ldr_key = key
        if fbo is None:
            return t.ldr_fbo
        vp = tuple(int(v) for v in viewport) if viewport is not None else (0, 0, width, height)
        if (vp[2], vp[3]) != (width, height):
            raise ValueError(f"viewport {vp} must have the render size {width}x{height}")
        if vp[:2] == (0, 0):
            self.ctx.copy_framebuffer(fbo, t.ldr_fbo)
            fbo.use()
            self.ctx.viewport = vp
        else:
            fbo.use()
            self.ctx.viewport = vp
            self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
            t.ldr_tex.use(_UNIT_HDR)
            u = self.programs.uniforms(self._copy)
            u.set("u_src", _UNIT_HDR)
            u.set("u_offset", vp[:2])
            self._copy_vao.render(moderngl.TRIANGLES, vertices=3)
        return fbo

    # -- readback ----------------------------------------------------------------------------
    def read_hdr(self, max_size: int | None = None) -> np.ndarray:
        """The last frame's linear HDR values ``(H, W, 3) float32``, row 0 = top (``max_size``: a
        GPU-averaged mip level, :meth:`relightviewer.render.targets.FrameTargets.read_hdr`)."""
        self._ensure_hdr()
        return self.targets.read_hdr(max_size)

    def _ensure_hdr(self, pixel: tuple[int, int] | None = None) -> None:
        """Draw the last frame's HDR target (or one ``pixel`` of it) if it was left unwritten."""
        frame = self.hdr_on_demand.missing()
        if frame is not None:
            self.render_hdr(*frame, pixel=pixel)

    def read_ldr(self, settings: RenderSettings | None = None) -> np.ndarray:
        """The last frame tone-mapped, ``(H, W, 3) uint8``, row 0 = top (re-tone-maps with
        ``settings`` or the last frame's settings when the internal target is stale); ``(H, W, 4)``
        with the alpha when ``background_opacity`` < 1."""
        settings = settings or self._last_settings
        t = self.targets
        if self.hdr_on_demand.approximate:  # the background from the display cube: the exact frame
            self._ensure_hdr()
        if t.hdr_fbo is not None and self._ldr_key != self._tonemap_key(settings):
            self._ensure_hdr()
            self._tonemap_pass(t.hdr_tex, settings, t.ldr_fbo, (0, 0, *t.size))
            self._ldr_key = self._tonemap_key(settings)
        return t.read_ldr(alpha=settings.background_opacity < 1)  # RGBA where the background is see-through

    def hdr_at(self, x: float, y: float) -> np.ndarray | None:
        """Linear HDR value ``(3,) float32`` of the last frame at pixel ``(x, y)`` (top-left
        origin), or ``None`` outside the frame — the cursor readout."""
        pixel = self.targets.gl_pixel(x, y)
        if pixel is not None:  # an unwritten HDR target: that pixel drawn (the readout while orbiting)
            self._ensure_hdr(pixel)
        return self.targets.hdr_at(x, y)

    def tonemap_image(self, hdr: np.ndarray, settings: RenderSettings) -> np.ndarray:
        """Tone-map an ``(H, W, 3)`` HDR array on the GPU with the shader the frames use →
        ``(H, W, 3) uint8`` (row 0 = top)."""
        settings.validate()
        return tonemap_array(self.ctx, hdr, lambda src, fbo, vp: self._tonemap_pass(src, settings, fbo, vp))

    # -- lifetime ----------------------------------------------------------------------------
    def release(self) -> None:
        """Free every GL object this renderer made (the context itself stays)."""
        self._release_scene()
        self.environments.release()
        self.targets.release()
        self.display_background.release()
        if self._shadow_fbo is not None:
            self._shadow_fbo.release()
            self._shadow_tex.release()
        self._shadow_fbo = self._shadow_tex = None
        self._shadow_key = None
        self.programs.release()
        self.textures.release()
        self._lod0_sampler.release()
