// The model: per-vertex normals, diffuse lighting from SH irradiance looked up by the normal,
// the view vector reflected about the normal looked up in the environment for shiny surfaces,
// the base texture modulating the result (the thesis's structure), made energy-conserving.
//
// One variant per material type, selected by a #define the renderer adds:
//   MATERIAL_DIFFUSE, MATERIAL_MIRROR, MATERIAL_GLASS, MATERIAL_GLOSSY;
// further defines: TONEMAP_OP (include/tonemap.glsl), WALL_COMPARE (the wall in thirds),
// ENV_BLEND (two probes mixed on the GPU, include/env.glsl), SUN_LIGHT (the probe's sun as a
// directional light: diffuse max(0, n.s) E_sun, the disc in mirror/glass reflections, a GGX
// highlight on glossy) and SUN_SHADOWS (its shadow map, include/sun.glsl).  Without SUN_LIGHT
// the source is the same as before these features (the sun, if any, is inside the SH).
// DIFFUSE_CUBE (include/diffuse.glsl): E(n) from an irradiance cube map instead of the SH.
// OCCLUSION (include/occlusion.glsl): the model's precomputed occlusion of its own environment
// (per vertex and side, relightviewer.lighting.occlusion) scales the diffuse light of the
// environment -- not the split-off sun, whose visibility is the shadow map.
// OCCLUSION_ATLAS (with OCCLUSION and SH_PER_VERTEX: a flat part drawn with its own triangles,
// relightviewer.render.share_atlas): the open share read per pixel from the part's share atlas
// (u_share_atlas, one bilinear fetch) at in_atlas_uv, the back side's half where the eye sees it.
// SH_PER_VERTEX (flat-shaded parts: a triangle's three vertex normals are equal): the SH
// irradiance E(n) and, with SUN_SHADOWS, the shadow-map coordinates (an affine function of the
// position for a fixed normal) are evaluated in the vertex shader, with n turned to the side
// that faces the eye there.  On a flat triangle n is one vector and the eye is on one side of its plane at every
// point, so this is the per-pixel value up to rounding; on llvmpipe the per-pixel SH (9 vec3
// terms and the rotation, 8 pixels per SIMD row) is ~a fifth of the model's fragment cost.
// Shading (uniform u_shading):
//   0 physical: diffuse = albedo * E / pi; reflection weighted by Fresnel F and taken out of
//               the diffuse part: F * L(r) + (1 - F) * albedo * E / pi.  In a constant
//               environment L = c this is <= c (white furnace).
//   1 thesis:   the plain additive mix  base * E / pi + k * L(r), k = u_thesis_k (no Fresnel,
//               nothing taken out of the diffuse part; brighter than the environment).
#version 330 core
#include "include/common.glsl"
#include "include/sh_basis.glsl"
#include "include/diffuse.glsl"
#if defined OCCLUSION
#include "include/occlusion.glsl"
#endif
#if defined SUN_LIGHT
#include "include/sun.glsl"
#endif

#if defined VERTEX_SHADER

uniform mat4 u_view_proj;
#if defined SH_PER_VERTEX || defined OCCLUSION
uniform vec3 u_eye;
#endif
#if defined SH_PER_VERTEX
uniform float u_env_strength;   // (the fragment stage's uniform) folded into v_irradiance
#endif
#if defined OCCLUSION_ATLAS
in vec2 in_atlas_uv;     // the corner's place in the share atlas (front half)
out vec2 v_atlas_uv;     // ... in the half of the side the eye sees
#elif defined OCCLUSION
in vec3 in_occ_front;    // open share of the front side's diffuse light (include/occlusion.glsl)
in vec3 in_occ_back;     // ... and of the back side's
#if !defined SH_PER_VERTEX
out vec3 v_occlusion;    // the open share of the environment's diffuse light
#endif
#endif
#if defined SH_PER_VERTEX
out vec3 v_irradiance;   // E(n) / pi x env strength of the eye-facing side (x the open share with OCCLUSION)
#if defined SUN_LIGHT
out float v_sun_cos;     // max(0, n.s) / pi of the eye-facing side (constant on a flat triangle)
#endif
#if defined SUN_SHADOWS
out vec3 v_shadow_coord; // shadow-map coordinates (affine in the position on a flat triangle)
#endif
#endif

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;

out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;

void main() {
    v_world = in_position;
    v_normal = in_normal;
    v_uv = in_uv;
#if defined OCCLUSION_ATLAS
    v_atlas_uv = atlas_uv(in_normal, u_eye - in_position, in_atlas_uv);
#elif defined OCCLUSION && !defined SH_PER_VERTEX
    v_occlusion = open_share(in_normal, u_eye - in_position, in_occ_front, in_occ_back);
#endif
#if defined SH_PER_VERTEX
    vec3 n = normalize(in_normal);
    if (dot(n, u_eye - in_position) < 0.0) n = -n;   // two-sided, as in the fragment shader
    v_irradiance = diffuse_irradiance(env_dir(n)) * (u_env_strength / PI);   // per vertex, not per pixel
  #if defined OCCLUSION && !defined OCCLUSION_ATLAS   // E(n) is one value on the triangle: E * lerp(share) = lerp(E * share)
    v_irradiance *= open_share(in_normal, u_eye - in_position, in_occ_front, in_occ_back);
  #endif
  #if defined SUN_LIGHT
    v_sun_cos = max(dot(n, u_sun_dir), 0.0) / PI;
  #endif
  #if defined SUN_SHADOWS
    v_shadow_coord = shadow_coord(in_position, n);
  #endif
#endif
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "include/brdf.glsl"

uniform vec3 u_eye;
uniform int u_shading;
uniform float u_thesis_k;
uniform float u_env_strength;  // scales the environment's light (diffuse, reflections), not the sun

uniform sampler2D u_tex0;      // base texture (or the wall map of the current mode)
uniform vec3 u_tex_scale[3];   // per-texture multiplier (radiance maps are normalised)
#if defined WALL_COMPARE       // variant for texture-set parts in compare mode: thirds along U
uniform sampler2D u_tex1;      // reflectance
uniform sampler2D u_tex2;      // hand-made texture
#endif

uniform vec3 u_albedo;
#if defined MATERIAL_MIRROR || defined MATERIAL_GLOSSY
uniform vec3 u_f0;
#endif
#if defined MATERIAL_GLASS
uniform float u_ior;
uniform vec3 u_tint;
#endif
#if defined MATERIAL_MIRROR || defined MATERIAL_GLASS || defined MATERIAL_GLOSSY
#include "include/env.glsl"
#endif
#if defined MATERIAL_GLOSSY
uniform float u_roughness;
// Prefiltered glossy levels: the renderer binds the two levels around this material's
// roughness (uniform per draw) and their blend weight; without glossy levels both are the
// environment itself, read at mip level roughness * max_lod.  No branches: llvmpipe would
// execute every side of one.
uniform samplerCube u_glossy_lo;
uniform samplerCube u_glossy_hi;
uniform float u_glossy_mix;
uniform float u_glossy_lod;

// world direction -> prefiltered radiance (a blend reads both probes' mip chains instead)
vec3 glossy_lookup(vec3 world_dir) {
  #if defined ENV_BLEND
    return env_lookup(world_dir, u_glossy_lod);
  #else
    vec3 d = env_dir(world_dir);
    return mix(textureLod(u_glossy_lo, d, u_glossy_lod).rgb, textureLod(u_glossy_hi, d, u_glossy_lod).rgb,
               u_glossy_mix);
  #endif
}
#endif

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
#if defined OCCLUSION_ATLAS
in vec2 v_atlas_uv;
uniform sampler2D u_share_atlas;   // RGBA32F: the front sides' shares, the back sides' above them
#elif defined OCCLUSION && !defined SH_PER_VERTEX
in vec3 v_occlusion;
#endif
#if defined SH_PER_VERTEX
in vec3 v_irradiance;
#if defined SUN_LIGHT
in float v_sun_cos;
#endif
#if defined SUN_SHADOWS
in vec3 v_shadow_coord;
#endif
#endif

#include "include/output.glsl"

vec3 base_color() {
#if defined WALL_COMPARE
    float third = clamp(floor(fract(v_uv.x) * 3.0), 0.0, 2.0);
    vec3 t;
    if (third < 0.5) t = texture(u_tex0, v_uv).rgb * u_tex_scale[0];
    else if (third < 1.5) t = texture(u_tex1, v_uv).rgb * u_tex_scale[1];
    else t = texture(u_tex2, v_uv).rgb * u_tex_scale[2];
    return u_albedo * max(t, vec3(0.0));
#else   // u_tex_scale > 0: the scale applied to the albedo, once per draw
    return (u_albedo * u_tex_scale[0]) * max(texture(u_tex0, v_uv).rgb, vec3(0.0));
#endif
}

void main() {
#if !(defined MATERIAL_DIFFUSE && defined SH_PER_VERTEX)   // a flat diffuse part needs neither n nor v
    vec3 n = normalize(v_normal);
    vec3 v = normalize(u_eye - v_world);       // towards the eye
    if (dot(n, v) < 0.0) n = -n;               // two-sided surfaces
    float cos_v = clamp(dot(n, v), 0.0, 1.0);
#endif
    vec3 base = base_color();
#if defined SH_PER_VERTEX
    vec3 diffuse_light = v_irradiance;   // E / pi x env strength (x the open share), from the vertices
#else
    vec3 diffuse_light = diffuse_irradiance(env_dir(n)) / PI;   // E / pi
    diffuse_light *= u_env_strength;   // RenderSettings.env_strength: the environment, not the sun
#endif
#if defined OCCLUSION_ATLAS
    diffuse_light *= texture(u_share_atlas, v_atlas_uv).rgb;
#elif defined OCCLUSION && !defined SH_PER_VERTEX
    diffuse_light *= v_occlusion;
#endif
#if defined SUN_LIGHT
  #if defined SH_PER_VERTEX && defined SUN_SHADOWS
    float sun_vis = sun_visibility_at(v_shadow_coord);
  #elif defined SH_PER_VERTEX
    float sun_vis = 1.0;
  #else
    float sun_vis = sun_visibility(v_world, n);
  #endif
  #if defined SH_PER_VERTEX
    diffuse_light += (v_sun_cos * sun_vis) * u_sun_e;
  #else
    diffuse_light += (max(dot(n, u_sun_dir), 0.0) * sun_vis / PI) * u_sun_e;
  #endif
#endif
    vec3 color;

#if defined MATERIAL_DIFFUSE
    if (u_shading == 0) color = min(base, vec3(1.0)) * diffuse_light;
    else color = base * diffuse_light;
#else
    vec3 r = reflect(-v, n);
  #if defined MATERIAL_GLOSSY
    vec3 refl = glossy_lookup(r) * u_env_strength;
  #else
    vec3 refl = env_lookup(r, 0.0) * u_env_strength;
    #if defined SUN_LIGHT
    refl += sun_vis * sun_disc(r);
    #endif
  #endif
  #if defined MATERIAL_MIRROR
    vec3 F = fresnel_schlick(u_f0, cos_v);
    vec3 under = min(base, vec3(1.0));
  #elif defined MATERIAL_GLOSSY
    vec3 F = fresnel_schlick_roughness(u_f0, cos_v, u_roughness);
    vec3 under = min(base, vec3(1.0));
  #else  // MATERIAL_GLASS: the transmitted rest shows the tinted, dark interior
    vec3 F = vec3(fresnel_dielectric(cos_v, u_ior));
    vec3 under = min(base * u_tint, vec3(1.0));
  #endif
  #if defined MATERIAL_GLOSSY && defined SUN_LIGHT
    // the sun split out of the probe is no longer in the prefiltered environment: its
    // highlight as a GGX lobe (energy max(0, n.s) E_sun times the specular BRDF)
    vec3 sun_spec = sun_vis * ggx_sun_specular(n, v, u_sun_dir, u_f0, u_roughness) * u_sun_e;
  #else
    vec3 sun_spec = vec3(0.0);
  #endif
    if (u_shading == 0) {
        color = F * refl + (1.0 - F) * under * diffuse_light + sun_spec;
    } else {
  #if defined MATERIAL_GLASS
        color = base * u_tint * diffuse_light + u_thesis_k * refl;
  #else
        color = base * diffuse_light + u_thesis_k * refl + u_thesis_k * sun_spec;
  #endif
    }
#endif
    emit(color);
}

#endif
