// OCCLUSION: the model's occlusion of its own environment, precomputed per vertex
// (relightviewer.lighting.occlusion): one bit per fixed world direction w_r (u_occ_dir, a
// Fibonacci sphere of u_occ_rays <= 256 directions), set where the ray from the vertex towards
// w_r (from the side of the surface that w_r faces) escapes the scene.  With L_r the
// environment's mean radiance over w_r's cell (u_occ_radiance, world axes: the renderer applies
// the probe's rotation and a blend there) the diffuse light of whatever model (SH9, irradiance
// cube, a given probe) is scaled by the open share
//     f = sum_r V_r max(0, n.w_r) L_r / sum_r max(0, n.w_r) L_r,
// the same rays for the blocked and the unblocked sum (exactly 1 where nothing is in the way).

uniform int u_occ_rays;
uniform vec3 u_occ_dir[256];
uniform vec3 u_occ_radiance[256];

// n: unit world normal of the side lit; v0, v1: the vertex's 256 visibility bits.  Returns the
// open share, per channel.
vec3 occlusion_factor(vec3 n, uvec4 v0, uvec4 v1) {
    vec3 open = vec3(0.0), all = vec3(0.0);
    for (int i = 0; i < u_occ_rays; ++i) {
        int w = i >> 5;
        uint word = w < 4 ? v0[w] : v1[w - 4];
        vec3 l = max(dot(n, u_occ_dir[i]), 0.0) * u_occ_radiance[i];
        all += l;
        if (((word >> uint(i & 31)) & 1u) != 0u) open += l;
    }
    return mix(vec3(1.0), open / max(all, vec3(1e-30)), greaterThan(all, vec3(0.0)));
}
