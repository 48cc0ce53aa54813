// The share atlas pass (relightviewer.render.share_atlas): one instance per re-meshed triangle
// and side, its corners in atlas texels (in_p0..2) and their open shares (in_s0..2).  Every
// texel centre inside a triangle gets the linear interpolation of its corners' shares (depth 0).
// A triangle with in_grow > 0 (an edge on its original triangle's boundary) also writes the
// padding that the frame's bilinear reads reach: the texel centres of its rectangle within
// in_grow texels of it (the triangle grown about its incentre; a sliver, inradius under half a
// texel: a triangle around its bounding box grown by in_grow), its share extrapolated linearly
// (a sliver's: the share of its nearest point), its depth the distance, so a texel keeps the
// exact value of the triangle it lies in, else the nearest triangle's.  in_grow < 0: one share
// (in_s0) on the whole rectangle (an original triangle whose shares are one constant).
#version 330 core

#if defined VERTEX_SHADER

uniform vec2 u_size;     // the atlas texture's texels
in float in_corner;      // 0, 1, 2: which corner of the instance's triangle this vertex is
in vec2 in_p0;
in vec2 in_p1;
in vec2 in_p2;
in float in_grow;
in vec4 in_rect;         // x0, y0, x1, y1 (texels): the original triangle's rectangle
in vec3 in_s0;
in vec3 in_s1;
in vec3 in_s2;
flat out vec4 v_box;     // the texels this instance may write
flat out float v_grow;
flat out vec2 v_p0;
flat out vec2 v_p1;
flat out vec2 v_p2;
flat out vec3 v_s0;
flat out vec3 v_s1;
flat out vec3 v_s2;

void main() {
    int k = int(in_corner + 0.5);
    vec2 q = k == 0 ? in_p0 : (k == 1 ? in_p1 : in_p2);
    vec4 box = vec4(min(in_p0, min(in_p1, in_p2)) - in_grow, max(in_p0, max(in_p1, in_p2)) + in_grow);
    box = in_grow < 0.0 ? in_rect : vec4(max(box.xy, in_rect.xy), min(box.zw, in_rect.zw));
    vec3 side = vec3(length(in_p1 - in_p2), length(in_p2 - in_p0), length(in_p0 - in_p1));
    float perimeter = max(side.x + side.y + side.z, 1e-30);
    vec2 d1 = in_p1 - in_p0, d2 = in_p2 - in_p0;
    float r = abs(d1.x * d2.y - d1.y * d2.x) / perimeter;   // inradius
    if (in_grow > 0.0 && r >= 0.5) {   // grown about its incentre: its edges move out by in_grow
        vec3 li = side / perimeter;
        vec2 incentre = li.x * in_p0 + li.y * in_p1 + li.z * in_p2;
        q = incentre + (1.0 + in_grow / r) * (q - incentre);
    } else if (in_grow != 0.0) {   // a sliver, or a constant triangle's whole rectangle: a triangle
        vec2 size = box.zw - box.xy;  // around the box, (x0, y0), (x0 + 2w, y0), (x0, y0 + 2h)
        q = box.xy + vec2(k == 1 ? 2.0 * size.x : 0.0, k == 2 ? 2.0 * size.y : 0.0);
    }
    v_box = box;
    v_grow = in_grow;
    v_p0 = in_p0;
    v_p1 = in_p1;
    v_p2 = in_p2;
    v_s0 = in_s0;
    v_s1 = in_s1;
    v_s2 = in_s2;
    gl_Position = vec4(q / u_size * 2.0 - 1.0, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

flat in vec4 v_box;
flat in float v_grow;
flat in vec2 v_p0;
flat in vec2 v_p1;
flat in vec2 v_p2;
flat in vec3 v_s0;
flat in vec3 v_s1;
flat in vec3 v_s2;
out vec4 f_share;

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
    if (v_grow < 0.0) {   // one share on the whole original triangle: its rectangle
        gl_FragDepth = 0.0;
        f_share = vec4(v_s0, 1.0);
        return;
    }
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
    f_share = vec4(clamp(l.x * v_s0 + l.y * v_s1 + l.z * v_s2, 0.0, 1.0), 1.0);
}

#endif
