// Irradiance from 9 real spherical-harmonic coefficients (Ramamoorthi & Hanrahan 2001).
// u_sh_irradiance holds the coefficients of E itself (the cosine-lobe factors pi, 2pi/3, pi/4
// already applied on the CPU), so E(n) = sum_i c_i Y_i(n); radiance L everywhere gives E = pi L.
// Basis: include/sh_basis.glsl.
#include "include/sh_basis.glsl"

uniform vec3 u_sh_irradiance[9];

vec3 sh_irradiance(vec3 n) {
    float y[9];
    sh9_basis(n, y);
    vec3 e = vec3(0.0);
    for (int i = 0; i < 9; ++i) e += u_sh_irradiance[i] * y[i];
    // order-2 SH can ring slightly negative behind very bright suns; irradiance is >= 0
    return max(e, vec3(0.0));
}
