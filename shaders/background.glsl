// The environment probe drawn as the visible background (a full-screen triangle at the far
// plane, drawn after the model with depth test LEQUAL so hidden pixels are skipped).
// ENV_BLEND: two probes mixed by a weight (include/env.glsl).  SUN_LIGHT: the probe shown is
// the sun-free remainder and the sun is drawn back as a disc of its radiance E_sun / Omega_sun
// and angular radius (include/sun.glsl), so the sky still shows the sun.
#version 330 core
#include "include/common.glsl"

#if defined VERTEX_SHADER

out vec2 v_ndc;

void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2)) * 2.0 - 1.0;
    v_ndc = p;
    gl_Position = vec4(p, 1.0, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "include/env.glsl"
#if defined SUN_LIGHT
#include "include/sun.glsl"
#endif
uniform vec3 u_cam_right;    // world-space camera basis scaled by tan(fov/2) (and aspect)
uniform vec3 u_cam_up;
uniform vec3 u_cam_forward;
uniform bool u_show_background;
uniform vec3 u_background_color;

in vec2 v_ndc;

#include "include/output.glsl"

void main() {
    vec3 d = normalize(u_cam_forward + v_ndc.x * u_cam_right + v_ndc.y * u_cam_up);
    vec3 env = env_lookup(d, 0.0);
#if defined SUN_LIGHT
    env += sun_disc(d);
#endif
    // a select, not a branch (llvmpipe runs both sides of a branch, so one emit() only)
    emit(u_show_background ? env : u_background_color);
}

#endif
