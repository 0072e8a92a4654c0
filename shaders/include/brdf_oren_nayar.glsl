// rif.theory.brdf.OrenNayar (qualitative model): rho_ON = rho/pi (A + B t),
//   t = max(0, ux wx + uy wy) / max(uz, wz, ON_COS_MIN),  u = l/|l|, w = v/|v|
// (max(0, cos dphi) sin(alpha) tan(beta) in components). A and B come from the model's
// sigma (rif.theory.brdf.OrenNayar.ab, float64). A zero vector has no direction: its terms are 0.

#define BRDF_OREN_NAYAR 1

#if BRDF_OREN_NAYAR
const float ON_COS_MIN = 1e-6;  // rif.theory.brdf.ON_COS_MIN
const float OREN_NAYAR_PI = 3.14159265358979;

vec3 oren_nayar_unit(vec3 a) {
    float aa = dot(a, a);
    return aa > 0.0 ? a * inversesqrt(aa) : vec3(0.0);
}

// p = (rho, A, B)
float brdf_oren_nayar(vec3 l, vec3 v, vec3 p) {
    vec3 u = oren_nayar_unit(l);
    vec3 w = oren_nayar_unit(v);
    float d = max(max(u.z, w.z), ON_COS_MIN);
    float t = max(u.x * w.x + u.y * w.y, 0.0) / d;
    return p.x / OREN_NAYAR_PI * (p.y + p.z * t);
}
#endif
