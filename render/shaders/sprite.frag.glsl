#version 330
// Premultiplied RGBA sprites (stored BGRA) crossfaded: each crop is sampled at this canvas pixel
// relative to its own origin (a flipped crop mirrored within its width), zero outside it; the
// mix of two premultiplied colours is premultiplied, so blending is ONE, ONE_MINUS_SRC_ALPHA.
uniform sampler2DArray u_sheet;
uniform vec2 u_layer_size;  // the sheet's layer size; crops sit at each layer's top-left

flat in vec4 v_a;
flat in vec2 v_a_size;
flat in vec4 v_b;
flat in vec2 v_b_size;
flat in float v_weight;
out vec4 f_color;

vec4 crop(vec4 where, vec2 size) {
    vec2 local = gl_FragCoord.xy - where.xy;
    if (where.w > 0.5) {
        local.x = size.x - local.x;
    }
    if (any(lessThan(local, vec2(0.0))) || any(greaterThan(local, size))) {
        return vec4(0.0);
    }
    return texture(u_sheet, vec3(local / u_layer_size, where.z)).bgra;
}

void main() {
    vec4 a = crop(v_a, v_a_size);
    vec4 b = v_weight > 0.0 ? crop(v_b, v_b_size) : vec4(0.0);
    f_color = mix(a, b, v_weight);
}
