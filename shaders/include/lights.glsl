// The lights of one draw (rif.core.lights): a uniform array of at most MAX_LIGHTS.
//
// u_light_position[l] is homogeneous, so the kind of light is its w:
//   w = 1: a point light at (q, r, z); z = 0 is on the qr plane;
//   w = 0: a directional light, xyz the unit direction towards the light (z < 0).
// u_light_intensity[l] is the RGB intensity (a scalar light repeats it; a
// one-channel field reads .r). The lights beyond u_light_count are ignored.

#define MAX_LIGHTS 1

uniform vec4 u_light_position[MAX_LIGHTS];
uniform vec3 u_light_intensity[MAX_LIGHTS];
uniform int u_light_count;

bool light_is_point(int l) {
    return u_light_position[l].w != 0.0;
}
