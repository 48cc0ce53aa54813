// The share atlas on a lighting change (relightviewer.render.share_atlas): every texel's share
// from its map (shaders/share_atlas_map.glsl: three vertices and their weights, the same for
// the front half, rows [0, H), and the back half, [H, 2H)) and the re-meshed part's per-vertex
// shares (u_shares: texel 2 v + side of a 1024-wide RGBA32F texture).  One full-screen pass,
// over the texels the map fills only (EMPTY_MASK: the depth that says which).
#version 330 core

#if defined VERTEX_SHADER

#include "include/fullscreen.glsl"

void main() {
    gl_Position = vec4(fullscreen_ndc(), 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform usampler2D u_map;
uniform int u_height;    // H: the back half's first row

#if defined EMPTY_MASK
// Once per part: depth 1 where the map holds nothing (texels no frame reads: the rest of each
// rectangle, the packing's gaps), 0 where it holds a triangle's weights.  The update pass below
// then runs with the depth test '>' at depth 0.5, so llvmpipe skips the empty 4x4 blocks.
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    int side = p.y >= u_height ? 1 : 0;
    uvec4 m = texelFetch(u_map, ivec2(p.x, p.y - side * u_height), 0);
    gl_FragDepth = all(equal(m, uvec4(0u))) ? 1.0 : 0.0;
}
#else
uniform sampler2D u_shares;
out vec4 f_share;

vec3 share(uint vertex, int side) {
    int i = 2 * int(vertex) + side;
    return texelFetch(u_shares, ivec2(i & 1023, i >> 10), 0).rgb;
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    int side = p.y >= u_height ? 1 : 0;
    uvec4 m = texelFetch(u_map, ivec2(p.x, p.y - side * u_height), 0);
    vec2 w = vec2(float(m.w & 0xFFFFu), float(m.w >> 16)) * (6.0 / 65535.0) - 3.0;
    vec3 s = w.x * share(m.x, side) + w.y * share(m.y, side) + (1.0 - w.x - w.y) * share(m.z, side);
    f_share = vec4(clamp(s, 0.0, 1.0), 1.0);
}
#endif

#endif
