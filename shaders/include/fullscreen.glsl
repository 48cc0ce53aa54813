// The full-screen triangle (vertex stage): three vertices and no attributes, drawn with
// vao.render(TRIANGLES, vertices=3) from an attribute-less VAO.  Vertex 0, 1, 2 land at NDC
// (-1, -1), (3, -1), (-1, 3), a triangle that covers the whole viewport (the parts outside it
// are clipped), so every pixel is shaded exactly once with no diagonal seam.

vec2 fullscreen_ndc() {
    return vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2)) * 2.0 - 1.0;
}
