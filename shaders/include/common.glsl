// Shared definitions (included once per program by relightviewer.render.shaders).
// Conventions: right-handed, +Y up, the default view looks along -Z (shared/DESIGN.md).

const float PI = 3.14159265358979323846;

// Environment rotation: world direction -> probe direction (yaw about +Y), set on the CPU.
uniform mat3 u_env_rot;

vec3 env_dir(vec3 world_dir) {
    return u_env_rot * world_dir;
}
