// rif.theory.brdf.BlinnPhong: rho = diffuse + ks * max(0, h_z) ** n, h = (l + v) / |l + v|.
// l, v: unit vectors towards the light and the camera in the local frame (t, b, n).
//
// With s = l + v, r = |s|: 1 - h_z = (sx^2 + sy^2) / (r (r + sz)), no cancellation
// near the peak (include/brdf_powers.glsl). Where s = 0 (l = -v; rif.theory.brdf's guard
// |l + v| <= 1e-100 is below float32's range, so here s = 0) h has no direction and
// the lobe is 0, as it is where h_z <= 0.

#define BRDF_BLINN 1

#include "include/brdf_powers.glsl"

#if BRDF_BLINN

float brdf_blinn(vec3 l, vec3 v, float ks, float n, float diffuse) {
    vec3 s = l + v;
    float ss = dot(s, s);
    if (!(ss > 0.0) || s.z <= 0.0) {
        return diffuse;
    }
    float r = sqrt(ss);
    float y = dot(s.xy, s.xy) / (r * (r + s.z));
    return diffuse + ks * brdf_pow_1m(y, n);
}
#endif
