// Off-plane point lights and directional lights from per-pixel depth (docs/design.md §3), the
// float32 twin of rif.core.relight.surface_points and rif.core.relight.plane_query.
//
// Per pixel: the ray V = normalize(R inv(K) (u, v, 1)) (rif.Camera.rays), the depth a
// along it, the surface point A = C + a V. For a point light L on the camera's side of
// A (L_z < A_z) the line from A through L meets the qr plane at q* = A + t (L - A),
// t = A_z / (A_z - L_z) = |A q*| / |A L|, and the light's gain is t^2; for a directional
// light w (towards the light, w_z < 0) q* = A + s w, s = -A_z / w_z = |A q*|, gain s^2.
//
// DEPTH_MODE 0: no depth; the program relights on-plane lights only (nothing here runs).
// DEPTH_MODE 1: depth layers (rif.core.layers.LayeredDepth): u_depth_layer holds each pixel's
//   layer index (R8UI or R16UI; u_no_layer: no depth), u_layer_rep row 0 the table's
//   representative depths a_hat_rep. The pixel's depth is converted from a_hat_rep
//   along its own ray: z = a_hat_rep / kappa(cos phi), a = (z - C_z) / cos phi, with
//   kappa = sqrt(eps~ |cos phi| / (3 B0 |cos phi| + B1)) for a radiometric table and 1
//   for a z table (u_layer_kappa.x == 0).
// DEPTH_MODE 2: exact depth: u_depth (R32F) holds a itself, 0 where there is none.

#include "include/lights.glsl"
#include "include/bilinear_weights.glsl"  // the grid, for clamped_gain
#include "include/directional_field.glsl"

#define DEPTH_MODE 0

uniform mat3 u_ray_matrix;     // R * inverse(K): pixel (u, v, 1) -> world ray (unnormalised)
uniform vec3 u_camera_centre;  // C

vec3 pixel_ray() {
    vec3 d = u_ray_matrix * vec3(floor(gl_FragCoord.xy), 1.0);
    return d / sqrt(dot(d, d));
}

#if DEPTH_MODE == 1
uniform usampler2D u_depth_layer;
uniform sampler2D u_layer_rep;
uniform uint u_no_layer;
uniform vec3 u_layer_kappa;  // (eps~, 3 B0, B1) of a radiometric table; (0, 0, 0): z table

float pixel_depth(vec3 ray) {
    uint k = texelFetch(u_depth_layer, ivec2(gl_FragCoord.xy), 0).r;
    if (k == u_no_layer) {
        return 0.0;
    }
    float a_hat = texelFetch(u_layer_rep, ivec2(int(k), 0), 0).r;
    float c = abs(ray.z);
    float kappa = 1.0;
    if (u_layer_kappa.x > 0.0) {
        kappa = sqrt(u_layer_kappa.x * c / (u_layer_kappa.y * c + u_layer_kappa.z));
    }
    return (a_hat / kappa - u_camera_centre.z) / ray.z;
}
#elif DEPTH_MODE == 2
uniform sampler2D u_depth;

float pixel_depth(vec3 ray) {
    return texelFetch(u_depth, ivec2(gl_FragCoord.xy), 0).r;
}
#else
float pixel_depth(vec3 ray) {
    return 0.0;
}
#endif

// This pixel's surface point A; false where it has none (no depth, or not covered).
bool surface_point(out vec3 A) {
    vec3 ray = pixel_ray();
    float a = pixel_depth(ray);
    A = u_camera_centre + a * ray;
    return a > 0.0 && !isinf(a);
}

// Where the line from A towards light l meets the qr plane, and the light's gain
// (|A q*| / |A L|)^2 or |A q*|^2. False where a point light is not on the camera's
// side of A (L_z >= A_z): that pixel is unlit by it and not covered.
bool light_query_offplane(int l, vec3 A, out vec2 qr, out float gain) {
#if FIELD_DIRECTIONAL
    return direction_query_point(l, A, qr, gain);
#endif
    vec4 p = u_light_position[l];
    if (p.w == 0.0) {
        float s = -A.z / p.z;
        qr = A.xy + s * p.xy;
        gain = s * s;
        return true;
    }
    float gap = A.z - p.z;
    if (!(gap > 0.0)) {
        qr = vec2(0.0);
        gain = 0.0;
        return false;
    }
    float t = A.z / gap;
    qr = A.xy + t * (p.xy - A.xy);
    gain = t * t;
    return true;
}

// Under the clamp policy a q* outside the grid reads the edge sample at q_c; its value
// carries the falloff 1/|A q_c|^2, so the gain is taken from q_c, not q*: exact inside
// the grid (q_c = q*) and bounded outside (rif.core.relight.clamped_gain).
float clamped_gain(int l, vec3 A, vec2 qr) {
#if FIELD_DIRECTIONAL
    vec3 ap = u_light_position[l].xyz - A;  // unit irradiance at every sample, edge included
    return 1.0 / dot(ap, ap);
#endif
    vec2 last = u_grid_origin + u_grid_spacing * vec2(u_grid_size - 1);
    vec2 qc = clamp(qr, u_grid_origin, last);
    vec3 aq = vec3(qc - A.xy, -A.z);
    vec4 p = u_light_position[l];
    if (p.w == 0.0) {
        return dot(aq, aq);
    }
    vec3 al = p.xyz - A;
    return dot(aq, aq) / dot(al, al);
}
