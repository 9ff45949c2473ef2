#version 330
// Pass 1 geometry: tile triangles with corners in source pixels (x right, y down the image).
// Pixel row 0 goes to framebuffer row 0, so the composited picture keeps the image's top row
// first, like the frames and masks it reads.
uniform vec2 u_size;
in vec2 in_pixel;

void main() {
    gl_Position = vec4(in_pixel / u_size * 2.0 - 1.0, 0.0, 1.0);
}
