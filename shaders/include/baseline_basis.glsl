// The PTM and HSH weight vectors of rif/baselines.py (same names, same formulas): the
// light-dependent vector a baseline's per-pixel coefficients are dotted with.
//
// to_local: world -> the PTM/HSH frame (u, v, w) = (x, -y, -z); lights lie at w > 0.
// ptm_basis: [lu^2, lv^2, lu lv, lu, lv, 1] of the unit direction (Malzbender et al. 2001).
// hsh_basis: real hemispherical harmonics (Gautron et al. 2004) of order 2 (4 terms) or
// 3 (9 terms), term l^2 + l + m, written without the pole singularity through
// g = sqrt(w / (1 + w)) and t = 2 w - 1 (see rif.recover.baselines.hsh_basis).

#define MODEL_HSH 0   // 0: PTM (6 terms), 1: HSH
#define TERMS 6       // 6 (PTM), 4 (HSH order 2) or 9 (HSH order 3)

const float PI = 3.14159265358979323846;

vec3 to_local(vec3 v) {
    return vec3(v.x, -v.y, -v.z);
}

void light_weights(vec3 local, out float w[TERMS]) {
    vec3 d = normalize(local);
#if MODEL_HSH
    float u = d.x, v = d.y, z = clamp(d.z, 0.0, 1.0);
    float g = sqrt(z / (1.0 + z));
    float t = 2.0 * z - 1.0;
    float k1 = sqrt(3.0 / (2.0 * PI));
    w[0] = 1.0 / sqrt(2.0 * PI);
    w[1] = k1 * 2.0 * v * g;
    w[2] = k1 * t;
    w[3] = k1 * 2.0 * u * g;
#if TERMS == 9
    w[4] = sqrt(5.0 / (24.0 * PI)) * 24.0 * z * u * v / (1.0 + z);
    w[5] = sqrt(5.0 / (6.0 * PI)) * 6.0 * t * v * g;
    w[6] = sqrt(5.0 / (2.0 * PI)) * (3.0 * t * t - 1.0) / 2.0;
    w[7] = sqrt(5.0 / (6.0 * PI)) * 6.0 * t * u * g;
    w[8] = sqrt(5.0 / (24.0 * PI)) * 12.0 * z * (u * u - v * v) / (1.0 + z);
#endif
#else
    w[0] = d.x * d.x;
    w[1] = d.y * d.y;
    w[2] = d.x * d.y;
    w[3] = d.x;
    w[4] = d.y;
    w[5] = 1.0;
#endif
}
