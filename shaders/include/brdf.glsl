// Fresnel terms for the energy-conserving shading.

// Schlick 1994 approximation: F = f0 + (1 - f0)(1 - cos)^5.
vec3 fresnel_schlick(vec3 f0, float cos_theta) {
    float m = clamp(1.0 - cos_theta, 0.0, 1.0);
    float m2 = m * m;
    return f0 + (1.0 - f0) * (m2 * m2 * m);
}

// Schlick with the roughness damping of Lagarde (used with prefiltered environments): the
// grazing-angle reflectance rises to max(1 - roughness, f0) instead of 1.
vec3 fresnel_schlick_roughness(vec3 f0, float cos_theta, float roughness) {
    float m = clamp(1.0 - cos_theta, 0.0, 1.0);
    float m2 = m * m;
    return f0 + (max(vec3(1.0 - roughness), f0) - f0) * (m2 * m2 * m);
}

// Exact unpolarised Fresnel reflectance of a dielectric interface (outside medium 1, inside ior).
float fresnel_dielectric(float cos_i, float ior) {
    cos_i = clamp(cos_i, 0.0, 1.0);
    float sin_t2 = (1.0 - cos_i * cos_i) / (ior * ior);
    if (sin_t2 >= 1.0) return 1.0;
    float cos_t = sqrt(1.0 - sin_t2);
    float rs = (cos_i - ior * cos_t) / (cos_i + ior * cos_t);
    float rp = (ior * cos_i - cos_t) / (ior * cos_i + cos_t);
    return 0.5 * (rs * rs + rp * rp);
}

// Specular response of a GGX microfacet surface to a directional light of unit irradiance
// (Walter et al. 2007 distribution, Smith height-correlated visibility of Heitz 2014, Schlick
// Fresnel): D * Vis * F * max(0, n.l).  The roughness is clamped so a sharp lobe stays finite.
vec3 ggx_sun_specular(vec3 n, vec3 v, vec3 l, vec3 f0, float roughness) {
    float a = max(roughness * roughness, 2e-3);
    float a2 = a * a;
    vec3 h = normalize(v + l);
    float nl = max(dot(n, l), 0.0);
    float nv = max(dot(n, v), 1e-4);
    float nh = max(dot(n, h), 0.0);
    float d = nh * nh * (a2 - 1.0) + 1.0;
    float D = a2 / (PI * d * d);
    float vis = 0.5 / (nl * sqrt(nv * nv * (1.0 - a2) + a2) + nv * sqrt(nl * nl * (1.0 - a2) + a2) + 1e-7);
    return fresnel_schlick(f0, max(dot(v, h), 0.0)) * (D * vis * nl);
}
