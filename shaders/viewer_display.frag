#version 330 core
// The viewer's image (app/viewer/display.py): one field pixel per texel, drawn at an
// integer zoom (nearest) into the viewport of the image rectangle.
//
// Transfer (rif.io.images.to_display): x = clamp(E * u_gain, 0, 1) with
// u_gain = 2^exposure / I_max, sRGB-encoded with SRGB 1; the 8-bit framebuffer rounds
// 255 x. Error (rif.core.metrics.greylevel_error): e = max over channels |relit - truth| *
// 255 / I_max, coloured against the tolerance (app/viewer/display.py: error_colour).

#define CHANNELS 3
#define MODE 0   // 0 relit, 1 truth, 2 error, 3 coverage, 4 depth (one program per mode)
#define SRGB 0   // 1: sRGB-encode the display value
#define ADD_HELD 0  // 1: add u_held, the still lights' sum, to u_relit (app/viewer/source.py)

uniform sampler2D u_relit;   // relighter output: CHANNELS values, then the uncovered count
uniform sampler2D u_held;    // with ADD_HELD: the other lights, same layout
uniform sampler2D u_truth;   // ground truth exposure (same layout, count unused)
uniform sampler2D u_depth;   // r: depth scaled to [0, 1] (-1: none), g: layer (-1: none)
uniform vec2 u_origin;       // framebuffer pixel of the image's bottom-left corner
uniform float u_zoom;        // framebuffer pixels per field pixel
uniform ivec2 u_size;        // field width, height
uniform float u_gain;
uniform float u_error_scale; // 255 / I_max
uniform float u_tolerance;   // greylevels

out vec4 f_colour;

vec3 exposure_of(vec4 t) {
#if CHANNELS == 1
    return vec3(t.r);
#else
    return t.rgb;
#endif
}

float uncovered_of(vec4 t) {
#if CHANNELS == 1
    return t.g;
#else
    return t.a;
#endif
}

vec4 relit_at(ivec2 texel) {
    vec4 t = texelFetch(u_relit, texel, 0);
#if ADD_HELD
    t += texelFetch(u_held, texel, 0);
#endif
    return t;
}

vec3 transfer(vec3 e) {
    vec3 x = clamp(e * u_gain, 0.0, 1.0);
#if SRGB
    x = mix(1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, 12.92 * x, lessThanEqual(x, vec3(0.0031308)));
#endif
    return x;
}

vec3 error_colour(float e) {
    float t = e / u_tolerance;
    if (t <= 1.0) {
        return mix(vec3(0.05), vec3(0.10, 0.80, 0.20), t);
    }
    return mix(vec3(1.0, 0.65, 0.0), vec3(1.0, 0.0, 0.0), clamp((t - 1.0) / 3.0, 0.0, 1.0));
}

vec3 layer_colour(float layer) {
    // app/viewer/display.py depth_colour: alternate layers blue and amber.
    float k = mod(layer, 6.0);
    vec3 a = vec3(0.35, 0.55, 0.95), b = vec3(0.95, 0.75, 0.30);
    return (mod(layer, 2.0) < 0.5 ? a : b) * (0.55 + 0.09 * k);
}

void main() {
    vec2 p = (gl_FragCoord.xy - u_origin) / u_zoom;
    ivec2 texel = clamp(ivec2(int(floor(p.x)), u_size.y - 1 - int(floor(p.y))), ivec2(0), u_size - 1);
    vec3 colour;
#if MODE == 0
    colour = transfer(exposure_of(relit_at(texel)));
#elif MODE == 1
    colour = transfer(exposure_of(texelFetch(u_truth, texel, 0)));
#elif MODE == 2
    vec4 relit = relit_at(texel);
    vec3 d = abs(exposure_of(relit) - exposure_of(texelFetch(u_truth, texel, 0)));
    float e = max(d.r, max(d.g, d.b)) * u_error_scale;
    colour = uncovered_of(relit) > 0.0 ? vec3(0.10, 0.10, 0.35) : error_colour(e);
#elif MODE == 3
    vec4 relit = relit_at(texel);
    float y = dot(transfer(exposure_of(relit)), vec3(0.2126, 0.7152, 0.0722));
    colour = uncovered_of(relit) > 0.0 ? vec3(1.0, 0.0, 1.0) : vec3(0.5 * y);
#else
    vec2 d = texelFetch(u_depth, texel, 0).rg;
    float shade = 1.0 - 0.6 * max(d.r, 0.0);
    colour = d.r < 0.0 ? vec3(0.0) : (d.g >= 0.0 ? layer_colour(d.g) * shade : vec3(shade));
#endif
    f_colour = vec4(colour, 1.0);
}
