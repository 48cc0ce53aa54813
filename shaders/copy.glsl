// Copy the 8-bit frame into a caller's framebuffer at a viewport offset (used when the GUI's
// 3D view does not start at the framebuffer's origin; otherwise a blit is used).
#version 330 core

#if defined VERTEX_SHADER

#include "include/fullscreen.glsl"

void main() {
    gl_Position = vec4(fullscreen_ndc(), 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D u_src;
uniform ivec2 u_offset;
out vec4 f_color;

void main() {
    f_color = texelFetch(u_src, ivec2(gl_FragCoord.xy) - u_offset, 0);
}

#endif
