// OCCLUSION: the model's occlusion of its own environment, precomputed per vertex
// (relightviewer.lighting.occlusion): one bit per fixed world direction w_r (a Fibonacci sphere
// of 256), set where the ray from the vertex towards w_r (from the side of the surface that w_r
// faces) escapes the scene.  With L_r the environment's mean radiance over w_r's cell the open
// share of a side s.n is
//     f = sum_r V_r max(0, s.n.w_r) L_r / sum_r max(0, s.n.w_r) L_r,
// the same rays for the blocked and the unblocked sum (exactly 1 where nothing is in the way).
// It depends on the lighting and its rotation only, not on the camera, so the renderer computes
// it on the CPU when they change (relightviewer.render.meshes.GpuPart.update_occlusion) and
// hands both sides' values in as vertex attributes; the diffuse light of whatever model (SH9,
// irradiance cube, a given probe) is scaled by the share of the side the eye sees.

vec3 open_share(vec3 normal, vec3 to_eye, vec3 front, vec3 back) {
    return dot(normal, to_eye) >= 0.0 ? front : back;
}

// OCCLUSION_ATLAS: a corner's atlas uv in the half of the side the eye sees (the texture holds
// the front sides' shares in v < 0.5 and the back sides' in v >= 0.5: relightviewer.render.share_atlas)
vec2 atlas_uv(vec3 normal, vec3 to_eye, vec2 front_uv) {
    return dot(normal, to_eye) >= 0.0 ? front_uv : front_uv + vec2(0.0, 0.5);
}
