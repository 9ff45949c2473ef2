#version 330
// Soft edge, one band: multiplies what is already in the framebuffer (blend ZERO, SRC_COLOR)
// by the band's ramp, drawn across the band's viewport only. The ramp w(t) = smoothstep(t),
// t the distance from the picture's outer edge over the band's width, is a weight in linear
// light (w(t) + w(1 - t) = 1, so two projectors overlapping by the band sum to the picture);
// the framebuffer holds gamma-encoded values, so it is scaled by w^(1 / gamma). A corner in two
// bands is drawn twice and gets the product of both weights.
uniform vec2 u_origin;   // a point on the outer edge, in framebuffer pixels
uniform vec2 u_inward;   // the unit direction from that edge into the picture
uniform float u_width;   // the band's width in pixels
uniform float u_gamma;

out vec4 f_color;

void main() {
    float t = clamp(dot(gl_FragCoord.xy - u_origin, u_inward) / u_width, 0.0, 1.0);
    float factor = pow(t * t * (3.0 - 2.0 * t), 1.0 / u_gamma);
    f_color = vec4(vec3(factor), 1.0);
}
