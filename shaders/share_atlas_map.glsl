// The share atlas's map, drawn once per part (relightviewer.render.share_atlas): one instance
// per re-meshed triangle, its corners in atlas texels (in_p0..2) and their vertex numbers
// (in_v).  Each texel gets the three vertices and the weights whose sum gives its share
// (shaders/share_atlas.glsl does that sum on every lighting change): a texel centre inside a
// triangle its barycentric coordinates (depth 0).  A triangle with in_grow > 0 (an edge on its
// original triangle's boundary) also maps the padding that the frame's bilinear reads reach:
// the texel centres of its rectangle within in_grow texels of it (the triangle grown about its
// incentre; a sliver, inradius under half a texel: a triangle around its bounding box grown by
// in_grow), extrapolated linearly (a sliver: its nearest point's weights), its depth the
// distance, so a texel keeps the weights of the triangle it lies in, else the nearest one's.
#version 330 core

#if defined VERTEX_SHADER

uniform vec2 u_size;     // the atlas texture's texels
in float in_corner;      // 0, 1, 2: which corner of the instance's triangle this vertex is
in vec2 in_p0;
in vec2 in_p1;
in vec2 in_p2;
in float in_grow;
in vec4 in_rect;         // x0, y0, x1, y1 (texels): the original triangle's rectangle
in vec3 in_v;            // the corners' vertex numbers (exact as floats below 2^24)
flat out vec4 v_box;     // the texels this instance may write
flat out float v_grow;
flat out vec2 v_p0;
flat out vec2 v_p1;
flat out vec2 v_p2;
flat out uvec3 v_v;

void main() {
    int k = int(in_corner + 0.5);
    vec2 q = k == 0 ? in_p0 : (k == 1 ? in_p1 : in_p2);
    vec4 box = vec4(min(in_p0, min(in_p1, in_p2)) - in_grow, max(in_p0, max(in_p1, in_p2)) + in_grow);
    box = vec4(max(box.xy, in_rect.xy), min(box.zw, in_rect.zw));
    vec3 side = vec3(length(in_p1 - in_p2), length(in_p2 - in_p0), length(in_p0 - in_p1));
    float perimeter = max(side.x + side.y + side.z, 1e-30);
    vec2 d1 = in_p1 - in_p0, d2 = in_p2 - in_p0;
    float r = abs(d1.x * d2.y - d1.y * d2.x) / perimeter;   // inradius
    if (in_grow > 0.0 && r >= 0.5) {   // grown about its incentre: its edges move out by in_grow
        vec3 li = side / perimeter;
        vec2 incentre = li.x * in_p0 + li.y * in_p1 + li.z * in_p2;
        q = incentre + (1.0 + in_grow / r) * (q - incentre);
    } else if (in_grow > 0.0) {   // a sliver: a triangle around the grown box,
        vec2 size = box.zw - box.xy;  // (x0, y0), (x0 + 2w, y0), (x0, y0 + 2h)
        q = box.xy + vec2(k == 1 ? 2.0 * size.x : 0.0, k == 2 ? 2.0 * size.y : 0.0);
    }
    v_box = box;
    v_grow = in_grow;
    v_p0 = in_p0;
    v_p1 = in_p1;
    v_p2 = in_p2;
    v_v = uvec3(in_v + 0.5);
    gl_Position = vec4(q / u_size * 2.0 - 1.0, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

flat in vec4 v_box;
flat in float v_grow;
flat in vec2 v_p0;
flat in vec2 v_p1;
flat in vec2 v_p2;
flat in uvec3 v_v;
out uvec4 f_map;         // the vertices, and the first two weights in [-3, 3] as 16-bit fixed point

// barycentrics of the point of triangle (a, b, c) nearest to p (Ericson, Real-Time Collision
// Detection, 5.1.5)
vec3 nearest_bary(vec2 p, vec2 a, vec2 b, vec2 c) {
    vec2 ab = b - a, ac = c - a, ap = p - a;
    float d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) return vec3(1.0, 0.0, 0.0);
    vec2 bp = p - b;
    float d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) return vec3(0.0, 1.0, 0.0);
    float vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) { float v = d1 / max(d1 - d3, 1e-30); return vec3(1.0 - v, v, 0.0); }
    vec2 cp = p - c;
    float d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) return vec3(0.0, 0.0, 1.0);
    float vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) { float w = d2 / max(d2 - d6, 1e-30); return vec3(1.0 - w, 0.0, w); }
    float va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
        float w = (d4 - d3) / max((d4 - d3) + (d5 - d6), 1e-30);
        return vec3(0.0, 1.0 - w, w);
    }
    float denom = 1.0 / max(va + vb + vc, 1e-30);
    return vec3(1.0 - (vb + vc) * denom, vb * denom, vc * denom);
}

void main() {
    vec2 q = gl_FragCoord.xy;
    if (any(lessThan(q, v_box.xy)) || any(greaterThan(q, v_box.zw))) discard;
    vec2 d1 = v_p1 - v_p0, d2 = v_p2 - v_p0, w = q - v_p0;
    float det = d1.x * d2.y - d1.y * d2.x;
    if (abs(det) < 1e-12) discard;   // a degenerate triangle covers nothing
    vec2 l12 = vec2(w.x * d2.y - w.y * d2.x, d1.x * w.y - d1.y * w.x) / det;
    vec3 l = vec3(1.0 - l12.x - l12.y, l12);
    float depth = 0.0;
    if (min(l.x, min(l.y, l.z)) < 0.0) {   // outside: the padding (v_grow > 0) or a neighbour's texel
        vec3 n = nearest_bary(q, v_p0, v_p1, v_p2);
        float dist = length(q - (n.x * v_p0 + n.y * v_p1 + n.z * v_p2));
        if (dist > v_grow) discard;
        float perimeter = length(d1) + length(d2) + length(v_p2 - v_p1);
        if (abs(det) < 0.5 * perimeter) l = n;   // inradius |det| / perimeter < 0.5: no extrapolation
        depth = dist / (2.0 * v_grow);
    }
    gl_FragDepth = depth;
    uvec2 fixed16 = uvec2(round((clamp(l.xy, -3.0, 3.0) + 3.0) / 6.0 * 65535.0));
    f_map = uvec4(v_v, fixed16.x | (fixed16.y << 16));
}

#endif
