#version 330
// Benchmark floor (benchmarks/render.py): the texture reads of composite.frag.glsl for each MODE
// and OPAQUE, drawn through the same pipeline, with no arithmetic beyond adding what was read,
// to show what the real shader costs above the memory traffic it cannot avoid.
uniform sampler2DArray u_frames;
uniform sampler2DArray u_masks;
uniform sampler2D u_flow;
uniform vec2 u_size;
uniform int u_mask;
uniform int u_layer_a;
uniform int u_layer_b;

out vec4 f_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
#if OPAQUE
    float mask = 1.0;
#else
    float mask = texelFetch(u_masks, ivec3(px, u_mask), 0).r;
#endif
#if MODE == 2
    vec2 uv = gl_FragCoord.xy / u_size;
    vec2 f = texture(u_flow, uv).xy;
    vec3 color = texture(u_frames, vec3(uv - f, u_layer_a)).rgb
               + texture(u_frames, vec3(uv + f, u_layer_b)).rgb;
#elif MODE == 1
    vec3 color = texelFetch(u_frames, ivec3(px, u_layer_a), 0).rgb
               + texelFetch(u_frames, ivec3(px, u_layer_b), 0).rgb;
#else
    vec3 color = texelFetch(u_frames, ivec3(px, u_layer_a), 0).rgb;
#endif
    f_color = vec4(color, mask);
}
