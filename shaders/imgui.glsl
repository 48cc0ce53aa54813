// Dear ImGui's draw lists (relightviewer.gui.imgui_renderer): 2D vertices in display
// coordinates through an orthographic matrix, the vertex colour (8-bit unorm RGBA) times the
// command's texture (the font atlas or a user texture), alpha-blended by the renderer.
#version 330 core

#if defined VERTEX_SHADER

uniform mat4 ProjMtx;
in vec2 Position;
in vec2 UV;
in vec4 Color;
out vec2 Frag_UV;
out vec4 Frag_Color;

void main() {
    Frag_UV = UV;
    Frag_Color = Color;
    gl_Position = ProjMtx * vec4(Position.xy, 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER

uniform sampler2D Texture;
in vec2 Frag_UV;
in vec4 Frag_Color;
out vec4 Out_Color;

void main() {
    Out_Color = Frag_Color * texture(Texture, Frag_UV.st);
}

#endif
