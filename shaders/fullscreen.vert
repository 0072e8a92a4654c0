#version 330 core
// One triangle that covers the whole viewport; draw 3 vertices, no attributes.
// Fragments then arrive at pixel centres: gl_FragCoord.xy = (u + 0.5, v + 0.5).

void main() {
    vec2 corner = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);
}
