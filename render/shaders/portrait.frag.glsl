#version 330
// The portrait's colour: frame a and frame b at the vertex's colour positions, crossfaded.
// BLEND is defined by the renderer: 0 reads frame a only (llvmpipe pays for every texture read
// a frame, even one a uniform weight of 0 throws away), 1 reads both.
uniform sampler2D u_colour_a;
uniform sampler2D u_colour_b;
uniform float u_weight;

in vec2 g_uv_a;
in vec2 g_uv_b;
out vec4 f_color;

void main() {
    vec3 colour = texture(u_colour_a, g_uv_a).rgb;
#if BLEND
    colour = mix(colour, texture(u_colour_b, g_uv_b).rgb, u_weight);
#endif
    f_color = vec4(colour, 1.0);
}
