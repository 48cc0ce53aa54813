// Full-screen tone-mapping pass: float32 HDR texture -> 8-bit display levels (used for
// exposure-only changes and for tone mapping arrays; full frames tone-map in place, see
// include/output.glsl).
#version 330 core

#if defined VERTEX_SHADER

#include "include/fullscreen.glsl"

void main() {
    gl_Position = vec4(fullscreen_ndc(), 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

#include "include/tonemap.glsl"

uniform sampler2D u_hdr;
uniform ivec2 u_offset;      // viewport origin in the target framebuffer

out vec4 f_color;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) - u_offset;
    vec4 hdr = texelFetch(u_hdr, p, 0);   // alpha: the background's opacity (1 for a 3-channel array)
    f_color = vec4(tonemap_display(hdr.rgb), hdr.a);
}

#endif
