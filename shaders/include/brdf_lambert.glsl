// rif.theory.brdf.Lambert: a constant BRDF value rho (not the albedo).
// l, v: unit vectors towards the light and the camera in the local frame (t, b, n).

#define BRDF_LAMBERT 1

#if BRDF_LAMBERT
float brdf_lambert(vec3 l, vec3 v, float rho) {
    return rho;
}
#endif
