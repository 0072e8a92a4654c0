// One chunk of the field in a 3D texture (rif/gl/textures.py):
// texel (x, y, z) = sample (i, j) of pixel (tile_origin + (x, y)) with
// z = (j - chunk_first.y) * chunk_nq + (i - chunk_first.x).
// The chunk draws the bilinear cells (i0, j0) with chunk_first <= (i0, j0) <= chunk_last.

#define CHANNELS 3

uniform sampler3D u_field;
uniform ivec2 u_tile_origin;      // framebuffer pixel of texel (0, 0)
uniform vec2 u_tile_inv_size;     // 1 / (tile width, tile height)
uniform ivec2 u_chunk_first;      // first sample (i, j) held by the chunk
uniform ivec2 u_chunk_last;       // last cell (i0, j0) drawn by the chunk
uniform int u_chunk_nq;           // samples per light row in the chunk
uniform float u_chunk_inv_depth;  // 1 / (texture depth)
uniform float u_storage_scale;    // undoes the power-of-two scale of the stored samples

bool chunk_holds(ivec2 ij0) {
    return all(greaterThanEqual(ij0, u_chunk_first)) && all(lessThanEqual(ij0, u_chunk_last));
}

// The texture depth of sample (i, j) of the chunk.
int chunk_slice(ivec2 ij) {
    ivec2 local = ij - u_chunk_first;
    return local.y * u_chunk_nq + local.x;
}
