// Irradiance from 9 real spherical-harmonic coefficients (Ramamoorthi & Hanrahan 2001).
// u_sh_irradiance holds the coefficients of E itself (the cosine-lobe factors pi, 2pi/3, pi/4
// already applied on the CPU), so E(n) = sum_i c_i Y_i(n); radiance L everywhere gives E = pi L.
// Basis order and constants: relightviewer.diffuse.sh.SH9_BASIS_CONSTANTS (the one Python basis).

uniform vec3 u_sh_irradiance[9];

vec3 sh_irradiance(vec3 n) {
    float x = n.x, y = n.y, z = n.z;
    vec3 e = u_sh_irradiance[0] * 0.282094791773878;
    e += u_sh_irradiance[1] * (0.488602511902920 * y);
    e += u_sh_irradiance[2] * (0.488602511902920 * z);
    e += u_sh_irradiance[3] * (0.488602511902920 * x);
    e += u_sh_irradiance[4] * (1.092548430592079 * x * y);
    e += u_sh_irradiance[5] * (1.092548430592079 * y * z);
    e += u_sh_irradiance[6] * (0.315391565252520 * (3.0 * z * z - 1.0));
    e += u_sh_irradiance[7] * (1.092548430592079 * x * z);
    e += u_sh_irradiance[8] * (0.546274215296040 * (x * x - y * y));
    // order-2 SH can ring slightly negative behind very bright suns; irradiance is >= 0
    return max(e, vec3(0.0));
}
