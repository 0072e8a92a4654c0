#version 330 core
// GL capture (capture.frag): instance b of a draw is light b of the batch, a rectangle
// over framebuffer rows [b H, (b + 1) H) of a viewport of u_batch_lights * H rows.
// Draw 4 vertices (triangle strip) per instance, no attributes.

uniform int u_batch_lights;  // lights (instances) in this draw

flat out int v_light;  // the light of the batch: gl_InstanceID

void main() {
    vec2 corner = vec2(float(gl_VertexID & 1), float((gl_VertexID >> 1) & 1));
    float y = (float(gl_InstanceID) + corner.y) / float(u_batch_lights);
    gl_Position = vec4(corner.x * 2.0 - 1.0, y * 2.0 - 1.0, 0.0, 1.0);
    v_light = gl_InstanceID;
}
