// Lobe powers in float32 without cancellation (rif.theory.brdf: a power x**k is exp(k log x)
// on x > 0 and exactly 0 for x <= 0).
//
// A lobe x**k with x near 1 and k in the hundreds needs log(x) far below float32's
// absolute step near 1 (2^-24), and GLSL's log2 promises only 2^-21 absolute on
// [0.5, 2]: pow(x, k) would lose about k of those steps. So every lobe base is passed
// as x = 1 - y with y computed directly (chords and cross terms, never a dot product
// near 1), and log2(1 - y) is taken from y by the atanh series where y is small, which
// keeps y's relative precision.

const float BRDF_LOG_SERIES_MAX = 0.25;  // y below this: series (truncation < 1e-9 relative)
const float BRDF_EXP2_MAX = 127.0;       // saturate: 2^127 < float32's largest finite value
const float BRDF_INV_LN2 = 1.4426950408889634;

// log2(1 - y) for y < 1.
float brdf_log2_1m(float y) {
    if (y < BRDF_LOG_SERIES_MAX) {
        // 1 - y = (1 - s) / (1 + s) with s = y / (2 - y): ln(1 - y) = -2 atanh(s)
        float s = y / (2.0 - y);
        float s2 = s * s;
        float series = 1.0 + s2 * (1.0 / 3.0 + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 + s2 / 9.0)));
        return -2.0 * BRDF_INV_LN2 * s * series;
    }
    return log2(1.0 - y);
}

// 2^a, saturated at 2^BRDF_EXP2_MAX instead of overflowing.
float brdf_exp2(float a) {
    return exp2(min(a, BRDF_EXP2_MAX));
}

// (1 - y)^k: 0 where the base 1 - y <= 0.
float brdf_pow_1m(float y, float k) {
    return y < 1.0 ? brdf_exp2(k * brdf_log2_1m(y)) : 0.0;
}
