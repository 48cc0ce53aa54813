// Fragment outputs of the HDR passes (model, background): attachment 0 holds the linear HDR
// colour (float32), attachment 1 the same pixel tone-mapped to 8 bits, so a full frame needs no
// separate tone-mapping pass (an exposure-only change runs shaders/tonemap.glsl instead).
#include "include/tonemap.glsl"

uniform float u_exposure;    // stops
uniform float u_gamma;
uniform float u_levels;      // N = 255

layout(location = 0) out vec4 f_color;
layout(location = 1) out vec4 f_ldr;

void emit(vec3 hdr) {
    f_color = vec4(hdr, 1.0);
    f_ldr = vec4(tonemap(hdr, u_exposure, u_gamma, u_levels) / u_levels, 1.0);
}
