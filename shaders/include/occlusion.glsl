// OCCLUSION: the model's occlusion of its own environment, precomputed per vertex and side
// (relightviewer.lighting.occlusion): D_k = integral of (1 - V) max(0, n.w) Y_k(w) dw, the
// transfer of what the scene blocks.  With the environment's radiance SH in world axes
// (u_sh_radiance: the diffuse light's SH / the cosine-lobe band factors, rotated by the renderer)
// the blocked irradiance is sum_k L_k D_k and the open one sum_k Abar_l L_k Y_k(n); the diffuse
// light of whatever model (SH9, irradiance cube, a given probe) is scaled by what stays open.
#include "include/sh_basis.glsl"

uniform vec3 u_sh_radiance[9];

// n: unit world normal of the side lit; d: that side's D_k.  Returns the open share, per channel.
vec3 occlusion_factor(vec3 n, float d[9]) {
    float y[9];
    sh9_basis(n, y);
    const float band[9] = float[9](3.141592653589793, 2.0943951023931953, 2.0943951023931953,
                                   2.0943951023931953, 0.7853981633974483, 0.7853981633974483,
                                   0.7853981633974483, 0.7853981633974483, 0.7853981633974483);
    vec3 blocked = vec3(0.0), open = vec3(0.0);
    for (int i = 0; i < 9; ++i) {
        blocked += u_sh_radiance[i] * d[i];
        open += u_sh_radiance[i] * (band[i] * y[i]);
    }
    return clamp(vec3(1.0) - blocked / max(open, vec3(1e-20)), 0.0, 1.0);
}
