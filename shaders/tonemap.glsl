// Full-screen tone-mapping pass: float32 HDR texture -> 8-bit display levels (used for
// exposure-only changes and for tone mapping arrays; full frames tone-map in place, see
// include/output.glsl).
#version 330 core
#include "include/tonemap.glsl"

#if defined VERTEX_SHADER

void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2)) * 2.0 - 1.0;
    gl_Position = vec4(p, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_hdr;
uniform ivec2 u_offset;      // viewport origin in the target framebuffer
uniform float u_exposure_scale;   // 2^exposure
uniform float u_inv_gamma;        // 1 / gamma

out vec4 f_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) - u_offset;
    vec3 hdr = texelFetch(u_hdr, p, 0).rgb;
    f_color = vec4(tonemap_display(hdr, u_exposure_scale, u_inv_gamma), 1.0);
}

#endif
