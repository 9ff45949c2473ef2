#version 330
// Pass 2 and presentation: show the part u_uv (u0, v0, u1, v1) of a texture across the
// viewport, linearly filtered. u_flip turns it upside down for a window, whose first row is the
// bottom of the screen (offscreen targets keep the image's top row first, ready for readback).
uniform sampler2D u_image;
uniform vec4 u_uv;
uniform bool u_flip;

in vec2 v_uv;
out vec4 f_color;

void main() {
    vec2 t = u_flip ? vec2(v_uv.x, 1.0 - v_uv.y) : v_uv;
    f_color = vec4(texture(u_image, mix(u_uv.xy, u_uv.zw, t)).rgb, 1.0);
}
