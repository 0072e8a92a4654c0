// The exposure of one surface point under one unit point light: rif.scenes.truth.light_geometry
// and rif.scenes.truth.reflect, the one exposure formula (docs/design.md §1, paper Sec. 4.1, c1 = 1):
//   E = rho(L, V) * (N.L) * irradiance * colour,  irradiance = 1 / d^2,
//   0 where N.L <= 0 (N.V > 0 holds on every pixel that is shaded: rif.scenes.truth.surface).
//
// Positions come in two float32 parts, hi + lo = the float64 position minus a reference
// point (rif/gl/capture.py): the difference light - point is then good to float32's
// precision of the distance d itself, not of the coordinates' size.

// The unit direction l towards the light and the irradiance 1 / d^2.
void light_geometry(vec3 light_hi, vec3 light_lo, vec3 point_hi, vec3 point_lo,
                    out vec3 l, out float irradiance) {
    vec3 delta = (light_hi - point_hi) + (light_lo - point_lo);
    float d2 = dot(delta, delta);
    l = delta * inversesqrt(d2);
    irradiance = d2 > 0.0 ? 1.0 / d2 : 0.0;
}

bool exposure_lit(float nl, float irradiance) {
    return nl > 0.0 && irradiance > 0.0;
}

vec3 exposure(float rho, float nl, float irradiance, vec3 color) {
    return (rho * nl * irradiance) * color;
}
