// rif.theory.brdf.Lafortune: rho = diffuse + sum_i max(0, Cx lx vx + Cy ly vy + Cz lz vz) ** k_i.
// l, v: unit vectors towards the light and the camera in the local frame (t, b, n).
//
// Each lobe is |c|^k (c_hat . l)^k with c = (Cx vx, Cy vy, Cz vz), written so that a
// stiff lobe (k ~ 1000) keeps float32 precision (include/brdf_powers.glsl):
//   c_hat . l = 1 - y,  y = |l - c_hat|^2 / 2   (both unit; y >= 1 is x <= 0: lobe off)
//   |c|^2 = B (1 - y_c),  y_c = sum_a (1 - C_a^2 / B) v_a^2  (|v| = 1, B = max_a C_a^2),
// so y_c is exactly 0 for the usual |Cx| = |Cy| = |Cz| lobes. u_lafortune_norm[i] holds
// (1 - Cx^2/B, 1 - Cy^2/B, 1 - Cz^2/B, k/2 log2 B), computed in float64 by rif/gl/capture.py.

#define BRDF_LAFORTUNE 1
#define LAFORTUNE_LOBES 1  // lobe slots over all materials

#include "include/brdf_powers.glsl"

#if BRDF_LAFORTUNE

uniform vec4 u_lafortune_lobe[LAFORTUNE_LOBES];  // (Cx, Cy, Cz, k), all materials' lobes
uniform vec4 u_lafortune_norm[LAFORTUNE_LOBES];  // see above

const float LAFORTUNE_YC_SERIES_MAX = 0.5;  // y_c above this: log2 |c|^2 directly

float lafortune_lobe(vec3 l, vec3 v, vec4 lobe, vec4 norm) {
    vec3 c = lobe.xyz * v;
    float cc = dot(c, c);
    if (!(cc > 0.0)) {
        return 0.0;  // c = 0: x = 0
    }
    vec3 d = l - c * inversesqrt(cc);
    float y = 0.5 * dot(d, d);
    if (y >= 1.0) {
        return 0.0;  // x <= 0
    }
    float k = lobe.w;
    float yc = dot(norm.xyz, v * v);
    float log2_c = yc < LAFORTUNE_YC_SERIES_MAX
        ? norm.w + (0.5 * k) * brdf_log2_1m(yc)  // k log2 |c|
        : (0.5 * k) * log2(cc);
    return brdf_exp2(log2_c + k * brdf_log2_1m(y));
}

// first, count: the material's lobes in u_lafortune_lobe.
float brdf_lafortune(vec3 l, vec3 v, int first, int count, float diffuse) {
    float rho = diffuse;
    for (int i = 0; i < count; ++i) {
        rho += lafortune_lobe(l, v, u_lafortune_lobe[first + i], u_lafortune_norm[first + i]);
    }
    return rho;
}
#endif
