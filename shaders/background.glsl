// The environment probe drawn as the visible background (a full-screen triangle at the far
// plane, drawn after the model with depth test LEQUAL so hidden pixels are skipped).
// ENV_BLEND: two probes mixed by a weight (include/env.glsl).  SUN_LIGHT: the probe shown is
// the sun-free remainder and the sun is drawn back as a disc of its radiance E_sun / Omega_sun
// and angular radius (include/sun.glsl), so the sky still shows the sun.
#version 330 core
#include "include/common.glsl"

#if defined VERTEX_SHADER

#include "include/fullscreen.glsl"

uniform vec3 u_cam_right;    // world-space camera basis scaled by tan(fov/2) (and aspect)
uniform vec3 u_cam_up;
uniform vec3 u_cam_forward;

out vec3 v_probe_dir;        // view direction in probe space (not normalised)
#if defined SUN_LIGHT
out vec3 v_world_dir;        // view direction in world space (not normalised)
#endif

// The view direction is an affine function of the NDC position and the triangle has w = 1, so
// interpolating it from the three vertices gives each pixel's direction: no per-pixel basis
// arithmetic, rotation or normalisation (a cube lookup ignores the length; llvmpipe: -2 ms
// per 1080p screen of background).
void main() {
    vec2 p = fullscreen_ndc();
    vec3 d = u_cam_forward + p.x * u_cam_right + p.y * u_cam_up;
    v_probe_dir = env_dir(d);
#if defined SUN_LIGHT
    v_world_dir = d;
#endif
    gl_Position = vec4(p, 1.0, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "include/env.glsl"
#if defined SUN_LIGHT
#include "include/sun.glsl"
#endif
uniform bool u_show_background;
uniform vec3 u_background_color;

in vec3 v_probe_dir;
#if defined SUN_LIGHT
in vec3 v_world_dir;
#endif

#include "include/output.glsl"

void main() {
    vec3 env = env_lookup_probe(v_probe_dir, 0.0);
#if defined SUN_LIGHT
    env += sun_disc(normalize(v_world_dir));
#endif
    // a select, not a branch (llvmpipe runs both sides of a branch, so one emit() only)
    emit(u_show_background ? env : u_background_color);
}

#endif
