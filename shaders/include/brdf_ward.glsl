// rif.theory.brdf.Ward, anisotropic, with h = l + v:
//   rho = rho_d/pi + rho_s exp(-(hx^2/ax^2 + hy^2/ay^2)/hz^2) / (4 pi ax ay sqrt(lz vz)),
// the specular term exactly 0 where lz or vz is below WARD_Z_MIN.
// l, v: unit vectors towards the light and the camera in the local frame (t, b, n).

#define BRDF_WARD 1

#if BRDF_WARD
const float WARD_Z_MIN = 1e-6;  // rif.theory.brdf.WARD_Z_MIN
const float WARD_PI = 3.14159265358979;

// p = (rho_d, rho_s, alpha_x, alpha_y)
float brdf_ward(vec3 l, vec3 v, vec4 p) {
    float rho = p.x / WARD_PI;
    if (l.z < WARD_Z_MIN || v.z < WARD_Z_MIN) {
        return rho;
    }
    vec3 s = l + v;
    float q = s.x * s.x / (p.z * p.z) + s.y * s.y / (p.w * p.w);
    float k = p.y / (4.0 * WARD_PI * p.z * p.w);
    return rho + k * exp(-q / (s.z * s.z)) / sqrt(l.z * v.z);
}
#endif
