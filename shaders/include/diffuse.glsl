// Diffuse irradiance E(n) at a probe-space normal: the lighting session picks the model per frame
// (relightviewer.lighting.session): order-2 SH (include/sh.glsl) where that is within tolerance of
// exact, else (DIFFUSE_CUBE) an exactly computed irradiance cube map sampled by the normal -- the
// thesis's diffuse cube map -- or the user's own diffuse probe as it is.  With ENV_BLEND the two
// probes' irradiance cubes are mixed by weight (irradiance is linear in radiance).

#if defined DIFFUSE_CUBE
uniform samplerCube u_irradiance;
#if defined ENV_BLEND
uniform samplerCube u_irradiance_b;
uniform float u_irradiance_mix;     // weight of u_irradiance_b
#endif

vec3 diffuse_irradiance(vec3 n_probe) {
#if defined ENV_BLEND
    return mix(textureLod(u_irradiance, n_probe, 0.0).rgb, textureLod(u_irradiance_b, n_probe, 0.0).rgb,
               u_irradiance_mix);
#else
    return textureLod(u_irradiance, n_probe, 0.0).rgb;
#endif
}
#else
#include "include/sh.glsl"

vec3 diffuse_irradiance(vec3 n_probe) {
    return sh_irradiance(n_probe);
}
#endif
