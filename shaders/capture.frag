#version 330 core
// GL capture (rif.gl.capture.synthesize_gl): the field's samples rendered from the
// scene's G-buffer, the twin of rif.scenes.truth.synthesize with the BRDFs in GLSL.
//
// One instanced draw renders a batch of lights (capture.vert): the framebuffer is a
// stack of H x W images, light b of the batch in rows [b H, (b + 1) H), so a read of
// it is the samples' (B, H, W, C) memory as it is. Row y of an image is row y of the
// G-buffer arrays (texel rows as uploaded; nothing is flipped).
//
// Specialised per scene: MATERIALS, the BRDF_<MODEL> flags of the models it uses
// (the others compile to nothing) and LAFORTUNE_LOBES.

#define MATERIALS 1

#include "include/exposure.glsl"
#include "include/brdf_lambert.glsl"
#include "include/brdf_lafortune.glsl"
#include "include/brdf_blinn.glsl"
#include "include/brdf_ward.glsl"
#include "include/brdf_oren_nayar.glsl"

// model ids: rif.gl.capture.MODELS
const int MODEL_LAMBERT = 0;
const int MODEL_LAFORTUNE = 1;
const int MODEL_BLINN = 2;
const int MODEL_WARD = 3;
const int MODEL_OREN_NAYAR = 4;

// The G-buffer (rif.scenes.truth.surface), RGBA32F (W, H) textures, row y = image row y:
//   u_surface_hi  xyz: position - reference, float32 part   w: material, -1 not shaded
//   u_surface_lo  xyz: position - reference, remainder      w: V in the local frame, t
//   u_normal      xyz: unit normal n                         w: V in the local frame, b
//   u_tangent     xyz: unit tangent t (b = n x t)            w: V in the local frame, n
uniform sampler2D u_surface_hi;
uniform sampler2D u_surface_lo;
uniform sampler2D u_normal;
uniform sampler2D u_tangent;
// Light positions - reference (hi + lo parts, RGBA32F): light b of batch r at texel (b, r).
uniform sampler2D u_light_hi;
uniform sampler2D u_light_lo;
uniform int u_batch;   // r
uniform int u_height;  // H

uniform int u_material_model[MATERIALS];
uniform vec4 u_material_param[MATERIALS];  // per model: see rif.gl.capture.material_uniforms
uniform vec3 u_material_color[MATERIALS];  // colour factor per channel (one channel: .r)

out vec4 f_sample;

float material_brdf(int m, vec3 l, vec3 v) {
    int model = u_material_model[m];
    vec4 p = u_material_param[m];
#if BRDF_LAMBERT
    if (model == MODEL_LAMBERT) {
        return brdf_lambert(l, v, p.x);
    }
#endif
#if BRDF_LAFORTUNE
    if (model == MODEL_LAFORTUNE) {
        return brdf_lafortune(l, v, int(p.y), int(p.z), p.x);
    }
#endif
#if BRDF_BLINN
    if (model == MODEL_BLINN) {
        return brdf_blinn(l, v, p.x, p.y, p.z);
    }
#endif
#if BRDF_WARD
    if (model == MODEL_WARD) {
        return brdf_ward(l, v, p);
    }
#endif
#if BRDF_OREN_NAYAR
    if (model == MODEL_OREN_NAYAR) {
        return brdf_oren_nayar(l, v, p.xyz);
    }
#endif
    return 0.0;
}

flat in int v_light;

void main() {
    ivec2 pixel = ivec2(int(gl_FragCoord.x), int(gl_FragCoord.y) - v_light * u_height);
    f_sample = vec4(0.0);
    vec4 hi = texelFetch(u_surface_hi, pixel, 0);
    int m = int(hi.w);
    if (m < 0) {
        return;
    }
    vec4 lo = texelFetch(u_surface_lo, pixel, 0);
    vec4 n = texelFetch(u_normal, pixel, 0);
    vec4 t = texelFetch(u_tangent, pixel, 0);
    ivec2 light = ivec2(v_light, u_batch);
    vec3 l;
    float irradiance;
    light_geometry(texelFetch(u_light_hi, light, 0).xyz, texelFetch(u_light_lo, light, 0).xyz,
                   hi.xyz, lo.xyz, l, irradiance);
    float nl = dot(l, n.xyz);
    if (!exposure_lit(nl, irradiance)) {
        return;
    }
    vec3 ll = vec3(dot(l, t.xyz), dot(l, cross(n.xyz, t.xyz)), nl);
    float rho = material_brdf(m, ll, vec3(lo.w, n.w, t.w));
    f_sample = vec4(exposure(rho, nl, irradiance, u_material_color[m]), 0.0);
}
