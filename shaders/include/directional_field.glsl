// Directional fields (rif.core.directional): the light grid is over the plane at
// infinity, (u, v) = (w_x / -w_z, w_y / -w_z) for the unit direction w towards the light,
// and every sample has unit irradiance.
//
// FIELD_DIRECTIONAL 1: rif/gl/relighter.py writes a directional light as w = 0 with its
// (u, v) in xy (computed in float64, rounded once, like an on-plane light's (q, r)); it
// reads the grid there with gain 1, no depth. A point light (w = 1) at L reads the
// field from the surface point A at the direction of L - A, (u, v) = (L - A).xy / (A_z - L_z),
// with gain 1 / |AL|^2, on the camera's side of A only (L_z < A_z). Outside the grid the
// clamp policy keeps that gain: the edge sample's irradiance is 1 too.

#include "include/lights.glsl"

#define FIELD_DIRECTIONAL 0

// A directional light read without depth: its (u, v) and gain 1; false for point lights.
bool direction_query_grid(int l, out vec2 qr, out float gain) {
    vec4 p = u_light_position[l];
    qr = p.xy;
    gain = 1.0;
    return p.w == 0.0;
}

// A point light seen from A: the (u, v) of L - A and the gain 1 / |AL|^2; false where the
// light is not on the camera's side of A (L_z >= A_z): that pixel is unlit and not covered.
bool direction_query_point(int l, vec3 A, out vec2 qr, out float gain) {
    vec3 al = u_light_position[l].xyz - A;
    float gap = -al.z;
    if (!(gap > 0.0)) {
        qr = vec2(0.0);
        gain = 0.0;
        return false;
    }
    qr = al.xy / gap;
    gain = 1.0 / dot(al, al);
    return true;
}
