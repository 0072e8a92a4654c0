#version 330 core
// Relighting (rif.core.relight.relight): per pixel, the superposition over the lights of the
// bilinear interpolation of the four samples around each light's qr query, times its
// gain and intensity. On-plane lights query their own (q, r) with gain 1; with
// DEPTH_MODE != 0 (a scene with off-plane or directional lights) the others query q*
// from the pixel's surface point (include/offplane.glsl); on a directional field
// (FIELD_DIRECTIONAL 1, include/directional_field.glsl) directional lights query their
// (u, v) and point lights the direction from the surface point. One draw covers one field
// chunk and one batch of lights; rif/gl/relighter.py adds the draws of several chunks
// or batches.
//
// f_relit.rgb (or .r for one channel) is the relit value; the next component counts
// the reasons the pixel is not covered (a query outside the grid under POLICY_ZERO,
// the mask, an off-plane light with no surface point or not on the camera's side of
// it): coverage is "count == 0".

#include "include/lights_onplane.glsl"
#include "include/bilinear_weights.glsl"
#include "include/offplane.glsl"
#include "include/qr_fetch.glsl"
#include "include/mask.glsl"

out vec4 f_relit;

void main() {
    vec3 sum = vec3(0.0);
    float uncovered = mask_uncovered();
#if DEPTH_MODE != 0
    vec3 A;
    bool has_point = surface_point(A);
#endif
    for (int l = 0; l < u_light_count; ++l) {
        vec2 qr;
        float gain;
        bool offplane = !light_query_onplane(l, qr, gain);
        if (offplane) {
#if DEPTH_MODE != 0
            if (!has_point || !light_query_offplane(l, A, qr, gain)) {
                uncovered += 1.0;
                continue;
            }
#else
            continue;
#endif
        }
        ivec2 ij0;
        vec2 w;
        bool inside = bilinear_weights(qr, ij0, w);
#if POLICY_ZERO
        if (!inside) {
            uncovered += 1.0;
            continue;
        }
#elif DEPTH_MODE != 0
        if (offplane && !inside) {
            gain = clamped_gain(l, A, qr);
        }
#endif
        if (chunk_holds(ij0)) {
            sum += (gain * u_light_intensity[l]) * qr_fetch(ij0, w);
        }
    }
#if CHANNELS == 1
    f_relit = vec4(sum.r, uncovered, 0.0, 0.0);
#else
    f_relit = vec4(sum, uncovered);
#endif
}
