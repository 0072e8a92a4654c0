// The on-plane relight of one light (docs/design.md §3): the qr query is the light's own
// (q, r) and its gain is 1. Returns false for a light this feature cannot relight
// (off the plane or directional), which then contributes nothing; rif/gl/relighter.py
// refuses such lights before drawing unless a program includes the off-plane feature.

#include "include/lights.glsl"
#include "include/directional_field.glsl"

bool light_query_onplane(int l, out vec2 qr, out float gain) {
#if FIELD_DIRECTIONAL
    return direction_query_grid(l, qr, gain);  // a directional field: directional lights
#else
    vec4 p = u_light_position[l];
    qr = p.xy;
    gain = 1.0;
    return p.w != 0.0 && p.z == 0.0;
#endif
}
