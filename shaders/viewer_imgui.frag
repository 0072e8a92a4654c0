#version 330 core
// The viewer's panel: ImGui's vertex colour times its texture (the font atlas).

uniform sampler2D u_texture;

in vec2 v_uv;
in vec4 v_colour;

out vec4 f_colour;

void main() {
    f_colour = v_colour * texture(u_texture, v_uv);
}
