// Tone mapping (applied per pixel on the GPU; exposure and gamma are uniforms).
// The thesis's equation: LDR = clamp(N * (H * 2^exposure)^(1/gamma), 0, N), N = 255.
// The optional operators map x = H * 2^exposure into [0, 1] first, then the same power and N.
// relightviewer.render.tonemap.tonemap_reference is the numpy twin of this file.
//
// The operator ids TONEMAP_GAMMA, TONEMAP_REINHARD, ... are #defined by the loader
// (relightviewer.render.shaders.program_sources) from the one table
// relightviewer.render.tonemap.TONEMAP_IDS; the renderer picks one with TONEMAP_OP.  A new
// operator is a table entry there plus its branch in tm_operator below.
// TONEMAP_EV is no tone mapper but the false-colour exposure view (tm_false_colour).
#if !defined TONEMAP_GAMMA
#error "the TONEMAP_<NAME> ids are defined by relightviewer.render.shaders.program_sources"
#endif

uniform float u_exposure_scale;   // 2^exposure
uniform float u_inv_gamma;        // 1 / gamma

// Reinhard et al. 2002, per channel: x / (1 + x).
vec3 tm_reinhard(vec3 x) {
    return x / (1.0 + x);
}

// ACES filmic curve, Narkowicz 2015 fit ("ACES Filmic Tone Mapping Curve").
vec3 tm_aces(vec3 x) {
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}

// AgX-like (Troy Sobotka's AgX; the minimal fit by B. Wrensch, 2023): inset matrix, log2
// encoding over [-12.47, 4.03] stops, a sixth-order sigmoid fit, outset, display decoding
// (^2.2) so the result is linear in [0, 1] like the other operators.
vec3 tm_agx(vec3 x) {
    const mat3 inset = mat3(0.842479062253094, 0.0423282422610123, 0.0423756549057051,
                            0.0784335999999992, 0.878468636469772, 0.0784336,
                            0.0792237451477643, 0.0791661274605434, 0.879142973793104);
    const mat3 outset = mat3(1.19687900512017, -0.0528968517574562, -0.0529716355144438,
                             -0.0980208811401368, 1.15190312990417, -0.0980434501171241,
                             -0.0990297440797205, -0.0989611768448433, 1.15107367264116);
    const float min_ev = -12.47393;
    const float max_ev = 4.026069;
    vec3 v = inset * max(x, vec3(1e-10));
    v = clamp((log2(v) - min_ev) / (max_ev - min_ev), 0.0, 1.0);
    vec3 v2 = v * v;
    vec3 v4 = v2 * v2;
    v = 15.5 * v4 * v2 - 40.14 * v4 * v + 31.96 * v4 - 6.868 * v2 * v + 0.4298 * v2 + 0.1191 * v - 0.00232;
    v = outset * v;
    return pow(clamp(v, 0.0, 1.0), vec3(2.2));
}

// The operator is chosen at compile time (TONEMAP_OP, one program variant per operator):
// llvmpipe executes every side of a run-time branch, so a uniform switch would pay for all four.
#if !defined TONEMAP_OP
#error "TONEMAP_OP is not defined (relightviewer.render.shaders.tonemap_defines)"
#endif

// False-colour exposure view (TONEMAP_EV): the luminance of x = H * 2^exposure in stops from
// mid-grey, ev = log2(Y / 0.18) (Rec. 709 Y), one colour per whole stop (ev rounded): black
// below -6 stops (crushed), a hue ramp violet (-6) ... green (0, mid-grey) ... red (+6), white
// above +6 (blown).  Display values, no gamma.  Numpy twin: relightviewer.render.tonemap.false_colour.
const float EV_STOPS = 6.0;
vec3 tm_false_colour(vec3 x) {
    float y = dot(x, vec3(0.2126, 0.7152, 0.0722));
    float stop = floor(log2(max(y, 1e-30) / 0.18) + 0.5);
    if (stop < -EV_STOPS) return vec3(0.0);
    if (stop > EV_STOPS) return vec3(1.0);
    float h = (EV_STOPS - stop) * (4.5 / (2.0 * EV_STOPS));   // hue / 60 degrees: 0 red ... 4.5 violet
    return clamp(abs(mod(h + vec3(0.0, 4.0, 2.0), 6.0) - 3.0) - 1.0, 0.0, 1.0);
}

#if TONEMAP_OP != TONEMAP_EV
// The operator applied to x = H * 2^exposure (the identity for the thesis's gamma curve).
vec3 tm_operator(vec3 x) {
#if TONEMAP_OP == TONEMAP_GAMMA
    return x;
#elif TONEMAP_OP == TONEMAP_REINHARD
    return tm_reinhard(x);
#elif TONEMAP_OP == TONEMAP_ACES
    return tm_aces(x);
#elif TONEMAP_OP == TONEMAP_AGX
    return tm_agx(x);
#else
#error "TONEMAP_OP names no operator of tm_operator (relightviewer.render.tonemap.TONEMAP_IDS)"
#endif
}
#endif

// x^g for x >= 0, g > 0, clamped to [0, 1]: exp2(g log2 x) with the exponent field split off
// and short polynomials (log2 of the mantissa in [sqrt(1/2), sqrt(2)): degree 6, 3.8e-6 abs;
// exp2 of the fraction: degree 5, 8.4e-8 relative; powers of two stay exact) -- on llvmpipe ~40 % fewer instructions than
// the built-in pow (whose log2 divides and handles denormals, infinities and NaN); the result is
// within 3e-5 relative of x^g (0.008 of a code at g = 10), so the 8-bit codes are those of the
// numpy twin (tests/render/test_render_tonemap_gpu.py).  x = 0 gives 2^(-126 g), 0 in 8 bits
// for g >= 0.1 (the shortest gamma, 10, the tone mapper accepts); +inf gives 1.
vec3 tm_pow01(vec3 x, float g) {
    ivec3 b = floatBitsToInt(max(x, vec3(1e-38))) - 0x3F3504F3;    // offset: sqrt(1/2)'s bits
    vec3 e = vec3(b >> 23);                                         // exponent, from sqrt(1/2)
    vec3 t = intBitsToFloat((b & 0x007FFFFF) + 0x3F3504F3) - 1.0;    // mantissa - 1 in [-0.29, 0.41]
    vec3 l = e + t * (1.4427017997675267 + t * (-0.721208467555428 + t * (0.4797938841553034
             + t * (-0.3664132593847025 + t * (0.3184071183768001 + t * -0.20685812421656757)))));
    vec3 p = clamp(l * g, -126.0, 0.0);                              // x^g <= 1 needs p <= 0
    vec3 i = floor(p);
    vec3 f = p - i;
    vec3 m = 1.0 + f * (0.6931513628656089 + f * (0.24016415351263204 + f * (0.055800447061527515
             + f * (0.009016687624469747 + f * 0.0018671828641355077))));   // exactly 1 at f = 0
    return intBitsToFloat(floatBitsToInt(m) + (ivec3(i) << 23));
}

// The value an 8-bit (unorm) target stores, LDR / N in [0, 1]:
// clamp((tm_operator(H * 2^exposure))^(1/gamma), 0, 1), with u_exposure_scale = 2^exposure
// and u_inv_gamma = 1 / gamma computed once per frame on the CPU (the per-pixel exp2, division
// and the multiply/divide by N cost ~1 ms per 1080p screen on llvmpipe).
vec3 tonemap_display(vec3 hdr) {
    vec3 x = max(hdr, vec3(0.0)) * u_exposure_scale;
#if TONEMAP_OP == TONEMAP_EV
    return tm_false_colour(x);
#else
    return tm_pow01(tm_operator(x), u_inv_gamma);
#endif
}
