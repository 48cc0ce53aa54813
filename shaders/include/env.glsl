// The environment as seen by the shading: one probe cube, or (ENV_BLEND) two cubes mixed by a
// weight on the GPU -- a probe blend or the two neighbouring probes of a time of day.  Radiance
// is linear, so the mix of the lookups is the lookup of the mixed probe.

uniform samplerCube u_env;
#if defined ENV_BLEND
uniform samplerCube u_env_b;
uniform float u_env_mix;     // weight of u_env_b
#endif

// Radiance arriving from probe-space direction d (any length: a cube lookup uses d's major
// axis), read at mip level lod.
vec3 env_lookup_probe(vec3 d, float lod) {
#if defined ENV_BLEND
    return mix(textureLod(u_env, d, lod).rgb, textureLod(u_env_b, d, lod).rgb, u_env_mix);
#else
    return textureLod(u_env, d, lod).rgb;
#endif
}

// Radiance arriving from world direction d, read at mip level lod.
vec3 env_lookup(vec3 world_dir, float lod) {
    return env_lookup_probe(env_dir(world_dir), lod);
}
