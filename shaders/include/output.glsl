// Fragment outputs of the HDR passes (model, background): attachment 0 holds the linear HDR
// colour (float32), attachment 1 the same pixel tone-mapped to 8 bits, so a full frame needs no
// separate tone-mapping pass (an exposure-only change runs shaders/tonemap.glsl instead).
// LDR_ONLY (frames that write no HDR, render.targets.FrameTargets.begin): the 8-bit output alone,
// at location 0 of a framebuffer without the float attachment.
#include "include/tonemap.glsl"

#if defined LDR_ONLY
layout(location = 0) out vec4 f_ldr;
void emit(vec3 hdr) {
    f_ldr = vec4(tonemap_display(hdr), 1.0);
}
#else
layout(location = 0) out vec4 f_color;
layout(location = 1) out vec4 f_ldr;

void emit(vec3 hdr) {
    f_color = vec4(hdr, 1.0);
    f_ldr = vec4(tonemap_display(hdr), 1.0);
}
#endif
