// Depth pass from the sun for the shadow map: positions through the orthographic light
// matrix, depth only (the renderer sets a slope-scaled polygon offset for this pass).
#version 330 core

#if defined VERTEX_SHADER

uniform mat4 u_light_view_proj;
in vec3 in_position;

void main() {
    gl_Position = u_light_view_proj * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER

void main() {
}

#endif
