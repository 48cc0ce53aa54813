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
