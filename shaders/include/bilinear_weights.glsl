// The four samples around a qr point and their weights: rif.core.relight.bilinear_weights.
// Returns whether (q, r) lies inside the grid. Under POLICY_ZERO 0 (clamp) an outside
// point takes the edge sample's weights; under POLICY_ZERO 1 the caller drops it.
//
// Grid coordinates within GRID_SNAP of an integer are that integer (rif.core.relight's
// _snap): float32 q, q0, dq and the division put f = (q - q0) / dq up to about
// 9 unit roundoffs of (|q| + |q0|) / dq off, so a light meant to sit on a sample
// (or on the grid's edge) reproduces it exactly and counts as inside.

#define POLICY_ZERO 0

const float GRID_SNAP = 16.0 * 5.9604645e-8;  // 16 float32 unit roundoffs (2^-24)

uniform vec2 u_grid_origin;   // (q0, r0)
uniform vec2 u_grid_spacing;  // (dq, dr)
uniform ivec2 u_grid_size;    // (nq, nr)

bool bilinear_weights(vec2 qr, out ivec2 ij0, out vec2 w) {
    vec2 f = (qr - u_grid_origin) / u_grid_spacing;
    vec2 nearest = floor(f + 0.5);
    vec2 slack = GRID_SNAP * (abs(qr) + abs(u_grid_origin)) / u_grid_spacing;
    f = mix(f, nearest, lessThanEqual(abs(f - nearest), slack));
    vec2 last = vec2(u_grid_size - 1);
    bool inside = all(greaterThanEqual(f, vec2(0.0))) && all(lessThanEqual(f, last));
    f = clamp(f, vec2(0.0), last);
    ij0 = min(ivec2(floor(f)), u_grid_size - 2);
    w = f - vec2(ij0);
    return inside;
}
