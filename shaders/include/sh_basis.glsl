// The real SH basis of order 2 (9 functions) at a unit direction, in the order and normalisation
// of relightviewer.diffuse.sh.SH9_BASIS_CONSTANTS (the one Python basis) -- the one GLSL basis.

void sh9_basis(vec3 n, out float y[9]) {
    float x = n.x, yy = n.y, z = n.z;
    y[0] = 0.282094791773878;
    y[1] = 0.488602511902920 * yy;
    y[2] = 0.488602511902920 * z;
    y[3] = 0.488602511902920 * x;
    y[4] = 1.092548430592079 * x * yy;
    y[5] = 1.092548430592079 * yy * z;
    y[6] = 0.315391565252520 * (3.0 * z * z - 1.0);
    y[7] = 1.092548430592079 * x * z;
    y[8] = 0.546274215296040 * (x * x - yy * yy);
}
