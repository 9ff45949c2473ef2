#version 330
// Benchmark floor (benchmarks/render.py): the texture reads of a crossfading region in
// composite.frag.glsl (mask, frame a, frame b) and nothing else, to show what the real shader
// costs above the memory traffic it cannot avoid.
uniform sampler2DArray u_frames;
uniform sampler2DArray u_masks;
uniform int u_mask;
uniform int u_layer_a;
uniform int u_layer_b;

out vec4 f_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    f_color = vec4(texelFetch(u_frames, ivec3(px, u_layer_a), 0).rgb
                   + texelFetch(u_frames, ivec3(px, u_layer_b), 0).rgb,
                   texelFetch(u_masks, ivec3(px, u_mask), 0).r);
}
