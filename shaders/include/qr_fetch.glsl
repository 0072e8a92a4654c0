// Bilinear interpolation in qr of the four samples of cell ij0 with weights w,
// at this fragment's pixel, in storage units times u_storage_scale.
//
// VARIANT_EXACT 0 (hardware): the texture unit's LINEAR filter interpolates in q
//   between adjacent slices of one light row (z = slice + w.x, never past the row's
//   last sample because i0 <= nq - 2); x and y are sampled at texel centres; one
//   mix in r. Real GPUs quantise the filter weight (often 8 fractional bits).
// VARIANT_EXACT 1 (exact): four texelFetch and three mix in the shader, in float.

#include "include/field.glsl"

#define VARIANT_EXACT 0

// mix() at both ends exactly: drivers may evaluate mix(a, b, t) as a + t * (b - a)
// (llvmpipe does), which misses b at t = 1 by a rounding; a light on a sample must
// reproduce it bit for bit.
vec3 lerp_exact(vec3 a, vec3 b, float t) {
    return t >= 1.0 ? b : mix(a, b, t);
}

vec3 qr_fetch(ivec2 ij0, vec2 w) {
    int z0 = chunk_slice(ij0);
#if VARIANT_EXACT
    ivec3 t = ivec3(ivec2(gl_FragCoord.xy) - u_tile_origin, z0);
    ivec3 dz = ivec3(0, 0, u_chunk_nq);
    vec3 row0 = lerp_exact(texelFetch(u_field, t, 0).rgb,
                           texelFetch(u_field, t + ivec3(0, 0, 1), 0).rgb, w.x);
    vec3 row1 = lerp_exact(texelFetch(u_field, t + dz, 0).rgb,
                           texelFetch(u_field, t + dz + ivec3(0, 0, 1), 0).rgb, w.x);
#else
    vec2 xy = (gl_FragCoord.xy - vec2(u_tile_origin)) * u_tile_inv_size;
    float z = float(z0) + w.x + 0.5;
    vec3 row0 = texture(u_field, vec3(xy, z * u_chunk_inv_depth)).rgb;
    vec3 row1 = texture(u_field, vec3(xy, (z + float(u_chunk_nq)) * u_chunk_inv_depth)).rgb;
#endif
    return lerp_exact(row0, row1, w.y) * u_storage_scale;
}
