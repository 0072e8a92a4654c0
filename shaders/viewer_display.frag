#version 330 core
// The viewer's image (app/viewer/display.py): one field pixel per texel, drawn at any
// zoom (nearest, or bilinear between pixels' colours with SMOOTH) into the viewport of
// the image's visible part.
//
// Transfer (rif.io.images.to_display): x = clamp(E * u_gain, 0, 1) with
// u_gain = 2^exposure / I_max, sRGB-encoded with SRGB 1; the 8-bit framebuffer rounds
// 255 x. Error (rif.core.metrics.greylevel_error): e = max over channels |relit - truth| *
// 255 / I_max, coloured against the tolerance (app/viewer/display.py: error_colour).

#define CHANNELS 3
#define MODE 0   // 0 relit, 1 truth, 2 error, 3 coverage, 4 depth (one program per mode)
#define SRGB 0   // 1: sRGB-encode the display value
#define ADD_HELD 0  // 1: add u_held, the still lights' sum, to u_relit (app/viewer/source.py)
#define SMOOTH 0 // 1: bilinear magnification between field pixels' colours; 0: nearest

uniform sampler2D u_relit;   // relighter output: CHANNELS values, then the uncovered count
uniform sampler2D u_held;    // with ADD_HELD: the other lights, same layout
uniform sampler2D u_truth;   // ground truth exposure (same layout, count unused)
uniform sampler2D u_depth;   // r: depth scaled to [0, 1] (-1: none), g: layer (-1: none),
                             // b: coverage class (app/viewer/display.py: COVERAGE_CLASSES)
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

vec3 colour_map(float t) {
    // app/viewer/display.py colour_map: piecewise-linear viridis through 5 stops.
    const vec3 c0 = vec3(0.267, 0.005, 0.329), c1 = vec3(0.231, 0.322, 0.545);
    const vec3 c2 = vec3(0.129, 0.569, 0.549), c3 = vec3(0.369, 0.788, 0.384);
    const vec3 c4 = vec3(0.993, 0.906, 0.144);
    float s = clamp(t, 0.0, 1.0) * 4.0;
    if (s < 1.0) return mix(c0, c1, s);
    if (s < 2.0) return mix(c1, c2, s - 1.0);
    if (s < 3.0) return mix(c2, c3, s - 2.0);
    return mix(c3, c4, s - 3.0);
}

vec3 coverage_colour(float cls, vec3 relit) {
    // app/viewer/display.py COVERAGE_CLASSES: 0 not seen, 1 inside the grid, 2 outside
    // it (clamped or zero), 3 unlit by an off-plane light or without depth.
    float y = dot(relit, vec3(0.2126, 0.7152, 0.0722));
    float shade = 0.35 + 0.65 * y;
    if (cls < 0.5) return vec3(0.08);
    if (cls < 1.5) return vec3(0.20, 0.75, 0.35) * shade;
    if (cls < 2.5) return vec3(1.00, 0.55, 0.10) * shade;
    return vec3(0.30, 0.40, 1.00);
}

vec3 colour_at(ivec2 texel) {
#if MODE == 0
    return transfer(exposure_of(relit_at(texel)));
#elif MODE == 1
    return transfer(exposure_of(texelFetch(u_truth, texel, 0)));
#elif MODE == 2
    vec4 relit = relit_at(texel);
    vec3 d = abs(exposure_of(relit) - exposure_of(texelFetch(u_truth, texel, 0)));
    float e = max(d.r, max(d.g, d.b)) * u_error_scale;
    return uncovered_of(relit) > 0.0 ? vec3(0.10, 0.10, 0.35) : error_colour(e);
#elif MODE == 3
    return coverage_colour(texelFetch(u_depth, texel, 0).b, transfer(exposure_of(relit_at(texel))));
#else
    vec2 d = texelFetch(u_depth, texel, 0).rg;
    if (d.r < 0.0) return vec3(0.0);
    // near: bright; with depth layers, odd layers a little darker (bands)
    return colour_map(1.0 - d.r) * (d.g >= 0.0 && mod(d.g, 2.0) >= 0.5 ? 0.75 : 1.0);
#endif
}

ivec2 texel_of(vec2 p) {  // p: field coordinates, x right, y down from the top, centres at +0.5
    return clamp(ivec2(floor(p)), ivec2(0), u_size - 1);
}

void main() {
    vec2 p = (gl_FragCoord.xy - u_origin) / u_zoom;
    p.y = float(u_size.y) - p.y;  // rows from the top
#if SMOOTH
    vec2 s = p - 0.5;
    vec2 f = fract(s);
    ivec2 a = ivec2(floor(s));
    vec3 top = mix(colour_at(texel_of(vec2(a) + 0.5)), colour_at(texel_of(vec2(a) + vec2(1.5, 0.5))), f.x);
    vec3 bottom = mix(colour_at(texel_of(vec2(a) + vec2(0.5, 1.5))), colour_at(texel_of(vec2(a) + 1.5)), f.x);
    f_colour = vec4(mix(top, bottom, f.y), 1.0);
#else
    f_colour = vec4(colour_at(texel_of(p)), 1.0);
#endif
}
