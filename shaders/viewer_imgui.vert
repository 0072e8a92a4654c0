#version 330 core
// The viewer's panel (Dear ImGui draw lists, app/viewer/imgui_renderer.py): positions
// in window units, mapped to clip space by u_projection.

uniform mat4 u_projection;

in vec2 in_position;
in vec2 in_uv;
in vec4 in_colour;

out vec2 v_uv;
out vec4 v_colour;

void main() {
    v_uv = in_uv;
    v_colour = in_colour;
    gl_Position = u_projection * vec4(in_position, 0.0, 1.0);
}
