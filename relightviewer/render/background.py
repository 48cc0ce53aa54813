"""The visible background pass (moderngl): the environment at the far plane, with the background
controls of :class:`~relightviewer.render.settings.RenderSettings` — strength, blur from the
glossy prefiltered levels, opacity (``shaders/background.glsl``).

Drawn by :class:`~relightviewer.render.renderer.SceneRenderer` after the model, with depth test
``<=``, so only pixels the model left at the far plane are written.  Unblurred, the probe's
level 0 is read through the renderer's ``LINEAR`` sampler (the same texels as the mip filter, a
cheaper path on llvmpipe); blurred (``BACKGROUND_BLUR``), the two glossy levels around the
blur's roughness (:meth:`~relightviewer.render.environments.GpuEnvironment.glossy_levels`) or,
without levels and in a blend, the cube's own mip chain.

Camera-only viewer frames (the HDR target left unwritten, :class:`~relightviewer.render.targets.HdrOnDemand`)
draw the background from :class:`DisplayBackground`: an RGBA8 cube in probe space holding the
background already tone-mapped (``tonemap_display(env · strength)``, alpha = opacity), drawn by
this same pass into each face and rebuilt only when the lighting, the background settings or
the tone mapping change — one filtered 8-bit lookup per pixel instead of a float32 lookup and
the tone curve.  Every frame whose HDR target is written (read-back, the cursor readout, an
exposure change after a move, ``render_frames``, the same frame asked for again when the camera
stops) keeps the exact background, so the linear frame and every still picture are unchanged;
the 8-bit frame of a moving camera differs where tone mapping and bilinear filtering do not
commute: at high-contrast texel edges (benchmarks/render.md, 2026-12-21 22:45).  The unblurred
sun disc on screen and the false-colour view (``ev``) keep the exact pass.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from relightviewer.probe.layouts import cube_face_basis

__all__ = ["draw_background", "sun_lobe_exponent", "sun_disc_in_view", "DisplayBackground", "DISPLAY_SCALE"]

#: Face size of the display cube over the environment cube's (:class:`DisplayBackground`).
DISPLAY_SCALE = 1


def sun_lobe_exponent(blur: float, angular_radius: float) -> float:
    """Phong exponent ``s = 2/α² − 2`` of the blurred sun, ``α = max(blur², angular radius)``
    (the glossy prefilter's equivalent of GGX roughness ``blur``; never narrower than the disc,
    so a slight blur never shrinks the sun below its own size)."""
    alpha = max(float(blur) ** 2, float(angular_radius), 1e-4)
    return max(2.0 / (alpha * alpha) - 2.0, 0.0)


def sun_disc_in_view(sun_world, basis, tan_half_fov_y: float, aspect: float, angular_radius: float) -> bool:
    """Whether any view direction of the camera (``basis``: unit right, up, forward; the
    vertical half field of view's tangent, the aspect) can fall inside the sun's disc around
    ``sun_world`` (unit, world).  Conservative: ``False`` only where the disc's cone lies wholly
    outside one of the view frustum's four side planes (by more than 1e-3 rad), so a frame drawn
    without the disc (``SUN_LIGHT`` off in ``shaders/background.glsl``) is the same frame; on
    llvmpipe the per-pixel disc test is ~4 % of a default 1080p frame's instructions."""
    right, up, forward = (np.asarray(v, dtype=np.float64) for v in basis)
    s = np.asarray(sun_world, dtype=np.float64)
    margin = math.sin(min(float(angular_radius) + 1e-3, math.pi / 2))
    tx, ty = tan_half_fov_y * aspect, tan_half_fov_y
    for n in (tx * forward - right, tx * forward + right, ty * forward - up, ty * forward + up):
        if float(n @ s) < -margin * float(np.linalg.norm(n)):  # inward normals of the side planes
            return False
    return True


def _program(renderer, settings, blend: bool, sun: bool, blur: float):
    """``(program, vao, uniforms)`` of the exact ``background.glsl`` variant."""
    extra = {}
    if blend:
        extra["ENV_BLEND"] = None
    if sun:
        extra["SUN_LIGHT"] = None
    if blur > 0:
        extra["BACKGROUND_BLUR"] = None
    prog, vao = renderer.programs.fullscreen("background.glsl", settings.tonemap, extra)
    return prog, vao, renderer.programs.uniforms(prog)


def _set_view(u, right, up, forward) -> None:
    """The view basis, scaled by the half field of view's tangent (and the aspect)."""
    u.set("u_cam_right", tuple(float(v) for v in right))
    u.set("u_cam_up", tuple(float(v) for v in up))
    u.set("u_cam_forward", tuple(float(v) for v in forward))


def _draw_exact(renderer, settings, env_rot, lighting, env_a, env_b, sun_world, sun: bool,
                units: tuple[int, int, int], views, after=None) -> None:  # fmt: skip
    """The exact background pass (HDR and tone-mapped outputs) once per view ``(right, up,
    forward)`` into the bound framebuffer; ``after(i)`` is called after the ``i``-th."""
    unit_env, unit_env_b, unit_glossy = units
    blend = env_b is not None
    blur = float(settings.background_blur)
    bg, bg_vao, u = _program(renderer, settings, blend, sun, blur)
    u.set("u_env", unit_env)
    if blend:
        u.set("u_env_b", unit_env_b)
        u.set("u_env_mix", float(lighting.weight))
    if sun:
        renderer._set_sun(u, lighting.sun, sun_world)
    if blur > 0:
        lo, hi, mix, lod = env_a.glossy_levels(blur)
        if blend:  # both probes' mip chains
            lo = hi = env_a.cube
            mix, lod = 0.0, blur * min(env_a.max_lod, env_b.max_lod)
        lo.use(unit_glossy)
        hi.use(unit_glossy + 1)
        u.set("u_glossy_lo", unit_glossy)
        u.set("u_glossy_hi", unit_glossy + 1)
        u.set("u_glossy_mix", float(mix))
        u.set("u_glossy_lod", float(lod))
        if sun:
            u.set("u_sun_lobe", sun_lobe_exponent(blur, lighting.sun.angular_radius))
    u.write("u_env_rot", np.ascontiguousarray(env_rot.T).tobytes())
    u.set("u_show_background", bool(settings.show_background))
    u.set("u_background_color", tuple(float(c) for c in settings.background_color))
    u.set("u_background_strength", float(settings.background_strength))
    u.set("u_background_opacity", float(settings.background_opacity))
    renderer._set_tonemap(u, settings)
    # level 0 without mip filtering (unblurred): the same texels, a cheaper path on llvmpipe;
    # a blurred blend reads the mip chains, so it keeps the cubes' own filter
    lod0 = () if blur > 0 else (unit_env, unit_env_b) if blend else (unit_env,)
    for unit in lod0:
        renderer._lod0_sampler.use(unit)
    try:
        for i, view in enumerate(views):
            _set_view(u, *view)
            bg_vao.render(moderngl.TRIANGLES, vertices=3)
            if after is not None:
                after(i)
    finally:
        for unit in lod0:
            renderer._lod0_sampler.clear(unit)


def draw_background(renderer, camera, settings, env_rot, lighting, env_a, env_b, aspect: float, sun_world,
                    units: tuple[int, int, int], display: bool = False) -> bool:  # fmt: skip
    """Draw the background of one frame into the bound HDR framebuffer.

    ``env_a``/``env_b``: the frame's :class:`~relightviewer.render.environments.GpuEnvironment`
    (``env_b`` of a blend or ``None``), already bound to the units ``units[0]``/``units[1]``;
    ``units[2]`` and the next unit take the glossy levels when blurring (and the display cube).
    ``display``: the frame's HDR target is not written, so the background may come from the
    renderer's :class:`DisplayBackground` (its 8-bit output only).  Returns whether it did.
    """
    ctx = renderer.ctx
    blur = float(settings.background_blur)
    right, up, forward = camera.basis()
    t = math.tan(math.radians(camera.fov_y) / 2.0)
    # the sun's disc only where it can be on screen (a blurred sun is a wide lobe: always)
    sun = lighting.sun is not None and (blur > 0 or sun_disc_in_view(sun_world, (right, up, forward), t, aspect,
                                                                     lighting.sun.angular_radius))  # fmt: skip
    view = (right * t * aspect, up * t, forward)
    cache = renderer.display_background
    if display and cache.usable(settings, disc_on_screen=sun and blur <= 0):
        cache.draw(renderer, settings, env_rot, lighting, env_a, env_b, units, view)
        return True
    ctx.depth_func = "<="
    try:
        _draw_exact(renderer, settings, env_rot, lighting, env_a, env_b, sun_world, sun, units, [view])
    finally:
        ctx.depth_func = "<"
    return False


class DisplayBackground:
    """The background tone-mapped into an RGBA8 cube, for frames that write no HDR target.

    The background is a function of the view direction alone, so a camera-only frame can read
    it, already tone-mapped, from a cube: ``tonemap_display(env · strength)`` (the blurred
    sun's lobe included; alpha = opacity) in probe space, at :data:`DISPLAY_SCALE` × the
    environment cube's face size, texels drawn by the exact pass (at the environment's texel
    centres: the same values), filtered ``LINEAR``.  Rebuilt (:attr:`builds`) when what it
    shows changes: the environments and their blend, the blurred sun, the background settings,
    exposure, gamma, tone mapper; not for the camera, the environment's rotation (probe space),
    the shadows or the diffuse light.  ``enabled = False``: every frame draws the exact pass.
    """

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.enabled = True
        #: how many times the cube was (re)built
        self.builds = 0
        self.cube = None
        self._key = None
        self._fbo = self._face = self._pixels = None

    def usable(self, settings, disc_on_screen: bool) -> bool:
        """Whether a frame of ``settings`` may take its background from the cube: not with the
        unblurred sun disc on screen (a sharp disc a cube texel or two wide), not for the
        false-colour view (its hard stop bands)."""
        return self.enabled and not disc_on_screen and settings.tonemap != "ev"

    @staticmethod
    def _key_of(settings, lighting, size: int) -> tuple:
        """What the cube shows: the environments and their blend, the sun when blurred (its lobe),
        the tone mapping and background settings (not the shadows, the model, the diffuse light)."""
        env_b, sun = lighting.environment_b, lighting.sun
        lobe = None if sun is None or settings.background_blur <= 0 else (
            tuple(np.asarray(sun.direction, np.float64)), tuple(np.asarray(sun.irradiance, np.float64)),
            float(sun.solid_angle), float(sun.angular_radius))  # fmt: skip
        return (lighting.environment.key, None if env_b is None else (env_b.key, float(lighting.weight)), lobe, size,
                settings.exposure, settings.gamma, settings.tonemap, settings.show_background,
                tuple(settings.background_color), settings.background_strength, settings.background_blur,
                settings.background_opacity)  # fmt: skip

    def ensure(self, renderer, settings, lighting, env_a, env_b, units: tuple[int, int, int]) -> moderngl.TextureCube:
        """The cube for this frame's lighting and settings, rebuilt if it is stale (the
        environments bound to ``units[0]``/``units[1]`` as for :func:`draw_background`);
        leaves the framebuffer, viewport and depth test as they were."""
        n = max(env_a.size, env_b.size if env_b is not None else 0) * DISPLAY_SCALE
        key = self._key_of(settings, lighting, n)
        if key == self._key and self.cube is not None:
            return self.cube
        ctx = self.ctx
        if self.cube is None or self.cube.size != (n, n):
            self.release()
            self.cube = ctx.texture_cube((n, n), 4)
            self.cube.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._face = ctx.texture((n, n), 4)
            self._fbo = ctx.framebuffer([self._face])
            self._pixels = ctx.buffer(reserve=n * n * 4)
        previous, viewport = ctx.fbo, ctx.viewport
        sun = lighting.sun is not None and float(settings.background_blur) > 0  # the lobe (the disc: exact pass)
        sun_probe = None
        if sun:
            d = np.asarray(lighting.sun.direction, dtype=np.float64)
            sun_probe = d / np.linalg.norm(d)
        faces = [(b[1], b[2], b[0]) for b in cube_face_basis()]  # (right = +s, up = +t, forward = major axis)

        def copy_face(i: int) -> None:
            self._fbo.read_into(self._pixels, components=4)
            self.cube.write(i, self._pixels)

        self._fbo.use()
        ctx.viewport = (0, 0, n, n)
        ctx.disable(moderngl.DEPTH_TEST)
        ldr_only, renderer.programs.ldr_only = renderer.programs.ldr_only, True  # the 8-bit output alone
        try:
            identity = np.eye(3, dtype=np.float32)
            _draw_exact(renderer, settings, identity, lighting, env_a, env_b, sun_probe, sun, units, faces, copy_face)
        finally:
            renderer.programs.ldr_only = ldr_only
            if previous is not None:
                previous.use()
                ctx.viewport = viewport
            ctx.enable(moderngl.DEPTH_TEST)
        self._key = key
        self.builds += 1
        return self.cube

    def draw(self, renderer, settings, env_rot, lighting, env_a, env_b, units: tuple[int, int, int], view) -> None:
        """The background of a camera-only frame from the cube into the bound framebuffer (the
        8-bit target and the depth, :meth:`~relightviewer.render.targets.FrameTargets.begin`),
        depth test ``<=``."""
        cube = self.ensure(renderer, settings, lighting, env_a, env_b, units)
        prog, vao = renderer.programs.fullscreen("background.glsl", None, {"DISPLAY_CUBE": None})
        u = renderer.programs.uniforms(prog)
        cube.use(units[2])
        u.set("u_display", units[2])
        u.write("u_env_rot", np.ascontiguousarray(env_rot.T).tobytes())
        _set_view(u, *view)
        ctx = self.ctx
        ctx.depth_func = "<="
        try:
            vao.render(moderngl.TRIANGLES, vertices=3)
        finally:
            ctx.depth_func = "<"

    def release(self) -> None:
        for obj in (self._fbo, self._face, self._pixels, self.cube):
            if obj is not None:
                obj.release()
        self._fbo = self._face = self._pixels = self.cube = None
        self._key = None
