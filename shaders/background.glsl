// The environment probe drawn as the visible background (a full-screen triangle at the far
// plane, drawn after the model with depth test LEQUAL so hidden pixels are skipped).
// ENV_BLEND: two probes mixed by a weight (include/env.glsl).  SUN_LIGHT: the probe shown is
// the sun-free remainder and the sun is drawn back as a disc of its radiance E_sun / Omega_sun
// and angular radius (include/sun.glsl), so the sky still shows the sun.
// BACKGROUND_BLUR (RenderSettings.background_blur > 0): the probe is read from its glossy
// prefiltered levels around the blur's roughness (u_glossy_lo/hi mixed by u_glossy_mix, read at
// u_glossy_lod: level 0 of the levels, or the mip chain at blur * max_lod without levels or in a
// blend), and the sun is spread into a normalised Phong lobe E_sun (s+1)/(2 pi) cos^s, s =
// u_sun_lobe, which keeps its energy (the disc is the limit s -> infinity).
// u_background_strength scales the environment shown (not the light on the model, nor the plain
// colour of a hidden background); u_background_opacity is the alpha written for these pixels
// (the model writes 1), kept through the tone-mapping pass into saved PNGs.
// DISPLAY_CUBE (render.background.DisplayBackground, camera-only viewer frames whose HDR target
// is not written): the 8-bit output only, one filtered lookup of u_display, a probe-space RGBA8
// cube holding this pass's own tone-mapped output (alpha = opacity) drawn into its faces.
// LDR_ONLY (include/output.glsl): no HDR output, the 8-bit one at location 0.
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

#elif defined FRAGMENT_SHADER && defined DISPLAY_CUBE

uniform samplerCube u_display;
in vec3 v_probe_dir;
#if defined LDR_ONLY
layout(location = 0) out vec4 f_ldr;
#else
layout(location = 1) out vec4 f_ldr;   // attachment 0 (HDR) is masked
#endif

void main() {
    f_ldr = textureLod(u_display, v_probe_dir, 0.0);
}

#elif defined FRAGMENT_SHADER

#include "include/env.glsl"
#if defined SUN_LIGHT
#include "include/sun.glsl"
#endif
uniform bool u_show_background;
uniform vec3 u_background_color;
uniform float u_background_strength;
uniform float u_background_opacity;
#if defined BACKGROUND_BLUR
uniform samplerCube u_glossy_lo;
uniform samplerCube u_glossy_hi;
uniform float u_glossy_mix;
uniform float u_glossy_lod;
#if defined SUN_LIGHT
uniform float u_sun_lobe;
#endif
#endif

in vec3 v_probe_dir;
#if defined SUN_LIGHT
in vec3 v_world_dir;
#endif

#include "include/output.glsl"

void main() {
#if defined BACKGROUND_BLUR
  #if defined ENV_BLEND
    vec3 env = env_lookup_probe(v_probe_dir, u_glossy_lod);
  #else
    vec3 env = mix(textureLod(u_glossy_lo, v_probe_dir, u_glossy_lod).rgb,
                   textureLod(u_glossy_hi, v_probe_dir, u_glossy_lod).rgb, u_glossy_mix);
  #endif
  #if defined SUN_LIGHT
    float c = max(dot(normalize(v_world_dir), u_sun_dir), 0.0);
    env += u_sun_e * ((u_sun_lobe + 1.0) / (2.0 * PI) * pow(c, u_sun_lobe));
  #endif
#else
    vec3 env = env_lookup_probe(v_probe_dir, 0.0);
  #if defined SUN_LIGHT
    env += sun_disc(normalize(v_world_dir));
  #endif
#endif
    // a select, not a branch (llvmpipe runs both sides of a branch, so one emit() only)
    emit(u_show_background ? env * u_background_strength : u_background_color);
#if !defined LDR_ONLY
    f_color.a = u_background_opacity;
#endif
    f_ldr.a = u_background_opacity;
}

#endif
