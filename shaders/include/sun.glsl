// The probe's sun as a directional light (SUN_LIGHT), optionally with a shadow map (SUN_SHADOWS).
//
// Units (relightviewer.lighting.sunlight): u_sun_e is the sun's irradiance at normal incidence,
// E_sun = L_sun * Omega_sun, in probe radiance units x sr; a surface of normal n receives
// max(0, n.s) E_sun, in the same units as the SH irradiance of the sun-free remainder, so the
// two add.  u_sun_l = E_sun / Omega_sun is the disc's radiance, drawn where a view or mirror
// ray falls inside the disc of angular radius acos(u_sun_cos_radius).
//
// Shadows: u_shadow_matrix maps world positions to shadow-map coordinates in [0, 1]^3 (an
// orthographic projection along -s fitted to the casters, relightviewer.render.shadows); the
// map is a depth texture with hardware depth comparison, so one tap is a 2x2 bilinear PCF.
// That one tap is the filter (SHADOW_SINGLE_TAP, RenderSettings.shadow_softness <= 1): on
// llvmpipe a tap costs its memory traffic (a tap at one constant texel is free), and the four
// taps every shadowed frame used before issue 12 took +46 ms of CPU per 1080p frame of the
// default scene over no shadows, one tap +21 (benchmarks/render.md).  A softer edge
// (softness > 1) takes four such taps u_shadow_radius texels from the point along both axes.
// Bias (relightviewer.render.shadows.shadow_bias): the depth pass has a slope-scaled polygon
// offset; the lookup point moves along the eye-facing normal by
// (u_shadow_normal_offset.x * sin(theta) + u_shadow_normal_offset.y) world units, theta the
// angle between n and the sun: x covers the receiver's slope over the filter's footprint
// (it grows with the tap radius), y a smooth normal's deviation.  Points outside the map are lit.

uniform vec3 u_sun_dir;           // world, unit, towards the sun
uniform vec3 u_sun_e;             // irradiance at normal incidence
uniform vec3 u_sun_l;             // disc radiance
uniform float u_sun_cos_radius;   // cos of the disc's angular radius

#if defined SUN_SHADOWS
uniform sampler2DShadow u_shadow_map;
uniform mat4 u_shadow_matrix;
uniform float u_shadow_texel;          // 1 / map size
uniform float u_shadow_radius;         // PCF tap offset, texels
uniform vec2 u_shadow_normal_offset;   // world units: x per sin(theta), y constant

// Shadow-map coordinates of the point p with (eye-facing) normal n, normal offset applied.
// Affine in p for a fixed n: on a flat triangle it can be interpolated from the vertices
// (SH_PER_VERTEX variant of model.glsl).
vec3 shadow_coord(vec3 p, vec3 n) {
    float c = clamp(dot(n, u_sun_dir), 0.0, 1.0);
    vec3 q = p + n * (u_shadow_normal_offset.x * sqrt(1.0 - c * c) + u_shadow_normal_offset.y);
    return (u_shadow_matrix * vec4(q, 1.0)).xyz;
}

// Visibility of the sun at shadow-map coordinates s (1 outside the map).
float sun_visibility_at(vec3 s) {
  #if defined SHADOW_SINGLE_TAP
    float v = texture(u_shadow_map, s);
  #else
    float o = u_shadow_radius * u_shadow_texel;
    float v = 0.25 * (texture(u_shadow_map, vec3(s.xy + vec2(-o, -o), s.z))
                    + texture(u_shadow_map, vec3(s.xy + vec2(o, -o), s.z))
                    + texture(u_shadow_map, vec3(s.xy + vec2(-o, o), s.z))
                    + texture(u_shadow_map, vec3(s.xy + vec2(o, o), s.z)));
  #endif
    bool inside = all(greaterThanEqual(s, vec3(0.0))) && all(lessThanEqual(s, vec3(1.0)));
    return inside ? v : 1.0;
}

float sun_visibility(vec3 p, vec3 n) {
    return sun_visibility_at(shadow_coord(p, n));
}
#else
float sun_visibility(vec3 p, vec3 n) {
    return 1.0;
}
#endif

// The disc's radiance along a world direction (0 outside the disc).
vec3 sun_disc(vec3 d) {
    return dot(d, u_sun_dir) >= u_sun_cos_radius ? u_sun_l : vec3(0.0);
}
