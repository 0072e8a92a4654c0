// The field's coverage mask (rif.Field.mask): with HAS_MASK 1 an R8 texture over the
// whole framebuffer, 1 where a surface is seen. mask_uncovered() is 1.0 where nothing
// is seen, else 0.0.

#define HAS_MASK 0

#if HAS_MASK
uniform sampler2D u_mask;

float mask_uncovered() {
    return texelFetch(u_mask, ivec2(gl_FragCoord.xy), 0).r > 0.5 ? 0.0 : 1.0;
}
#else
float mask_uncovered() {
    return 0.0;
}
#endif
