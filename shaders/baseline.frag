#version 330 core
// A PTM or HSH baseline (rif/baselines.py, rif/gl/baseline.py) evaluated per pixel: for
// each light, the coefficient vector of the pixel (one texture-array layer per term) dotted
// with the light's weight vector (include/baseline_basis.glsl), times the light's
// irradiance scale (1/d^2 of a point light from the pixel's point, 1 for a directional
// light) and intensity; LRGB multiplies the luminance by the pixel's chroma. A point light
// at or below the point's horizon (w <= 0) or at the point contributes 0, as in NumPy.
//
// f_relit.rgb (or .r) is the value; the next component is 1 where the mask says nothing
// is seen (coverage is "== 0").

#include "include/baseline_basis.glsl"
#include "include/mask.glsl"

#define CHANNELS 3
#define LRGB 0        // 1: ptm-lrgb (luminance coefficients, u_chroma)
#define PER_PIXEL 1   // 1: directions from u_points (each pixel's point); 0: from u_centre
#define MAX_LIGHTS 1

uniform sampler2DArray u_coef;    // layer k: coefficient k per channel (.r for LRGB)
uniform sampler2D u_chroma;       // LRGB colour per pixel
uniform sampler2D u_points;       // world point each pixel's directions come from
uniform vec3 u_centre;
uniform float u_storage_scale;    // undoes the power-of-two scale of stored coefficients
uniform int u_light_count;
uniform vec4 u_light_position[MAX_LIGHTS];   // w = 1 point (position), w = 0 directional
uniform vec3 u_light_intensity[MAX_LIGHTS];

out vec4 f_relit;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
#if PER_PIXEL
    vec3 origin = texelFetch(u_points, px, 0).xyz;
#else
    vec3 origin = u_centre;
#endif
    vec3 coef[TERMS];
    for (int k = 0; k < TERMS; ++k) {
        coef[k] = texelFetch(u_coef, ivec3(px, k), 0).rgb;
    }
    vec3 sum = vec3(0.0);
    for (int l = 0; l < u_light_count; ++l) {
        vec3 dir = u_light_position[l].xyz;
        float scale = 1.0;
        if (u_light_position[l].w != 0.0) {
            dir -= origin;
            float d2 = dot(dir, dir);
            scale = d2 > 0.0 ? 1.0 / d2 : 0.0;
        }
        vec3 local = to_local(dir);
        if (!(local.z > 0.0) || scale == 0.0) {
            continue;
        }
        float w[TERMS];
        light_weights(local, w);
        vec3 value = vec3(0.0);
        for (int k = 0; k < TERMS; ++k) {
            value += w[k] * coef[k];
        }
#if LRGB
        value = value.r * texelFetch(u_chroma, px, 0).rgb;
#endif
        sum += (scale * u_light_intensity[l]) * value;
    }
    sum *= u_storage_scale;
#if CHANNELS == 1
    f_relit = vec4(sum.r, mask_uncovered(), 0.0, 0.0);
#else
    f_relit = vec4(sum, mask_uncovered());
#endif
}
