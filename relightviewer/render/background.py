"""The visible background pass (moderngl): the environment at the far plane, with the background
controls of :class:`~relightviewer.render.settings.RenderSettings` — strength, blur from the
glossy prefiltered levels, opacity (``shaders/background.glsl``).

Drawn by :class:`~relightviewer.render.renderer.SceneRenderer` after the model, with depth test
``<=``, so only pixels the model left at the far plane are written.  Unblurred, the probe's
level 0 is read through the renderer's ``LINEAR`` sampler (the same texels as the mip filter, a
cheaper path on llvmpipe); blurred (``BACKGROUND_BLUR``), the two glossy levels around the
blur's roughness (:meth:`~relightviewer.render.environments.GpuEnvironment.glossy_levels`) or,
without levels and in a blend, the cube's own mip chain.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

__all__ = ["draw_background", "sun_lobe_exponent", "sun_disc_in_view"]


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


def draw_background(renderer, camera, settings, env_rot, lighting, env_a, env_b, aspect: float, sun_world,
                    units: tuple[int, int, int]) -> None:  # fmt: skip
    """Draw the background of one frame into the bound HDR framebuffer.

    ``env_a``/``env_b``: the frame's :class:`~relightviewer.render.environments.GpuEnvironment`
    (``env_b`` of a blend or ``None``), already bound to the units ``units[0]``/``units[1]``;
    ``units[2]`` and the next unit take the glossy levels when blurring.
    """
    ctx = renderer.ctx
    unit_env, unit_env_b, unit_glossy = units
    blend = env_b is not None
    blur = float(settings.background_blur)
    ctx.depth_func = "<="
    right, up, forward = camera.basis()
    t = math.tan(math.radians(camera.fov_y) / 2.0)
    extra = {}
    if blend:
        extra["ENV_BLEND"] = None
    # the sun's disc only where it can be on screen (a blurred sun is a wide lobe: always)
    sun = lighting.sun is not None and (blur > 0 or sun_disc_in_view(sun_world, (right, up, forward), t, aspect,
                                                                     lighting.sun.angular_radius))  # fmt: skip
    if sun:
        extra["SUN_LIGHT"] = None
    if blur > 0:
        extra["BACKGROUND_BLUR"] = None
    bg, bg_vao = renderer.programs.fullscreen("background.glsl", settings.tonemap, extra)
    u = renderer.programs.uniforms(bg)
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
    u.set("u_cam_right", tuple(right * t * aspect))
    u.set("u_cam_up", tuple(up * t))
    u.set("u_cam_forward", tuple(forward))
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
        bg_vao.render(moderngl.TRIANGLES, vertices=3)
    finally:
        for unit in lod0:
            renderer._lod0_sampler.clear(unit)
        ctx.depth_func = "<"
