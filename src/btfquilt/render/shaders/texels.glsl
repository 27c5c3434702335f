// Per-texel data of the synthesized texture, read through the Quilting Map and filtered in
// output space, mirroring btfquilt.render.reference.Taps:
//   level 0  the 4 output texels around the point, each looked up through the Quilting Map,
//            weighted bilinearly (no blocky magnification, no cracks at patch boundaries or at
//            the wrap: neighbours are output texels, taken modulo the output size);
//   mips     prefiltered dense per-texel data of the synthesized texture at output level
//            u_mip_first and coarser (hardware trilinear), blended in as lod rises from 0 to
//            u_mip_first (no shimmer under minification).
// Every decode is linear in the per-texel data, so filtering the data filters the model. The
// dense form (DECODE_DENSE) reads the taps itself (decode.glsl) and has no mips.

uniform usampler2D u_qmap;            // RG16UI: sample (row, col) per output texel
uniform float u_mip_first;            // output level held by u_mips' level 0 (>= 1)
uniform int u_filter;                 // 0 nearest, 1 bilinear, 2 bilinear + mips

// Fixed-size arrays and loops everywhere: constant indices after unrolling keep them in
// registers (dynamic indexing costs a gather per lane on software rasterizers).
ivec2 g_tap[4];       // sample texel (col, row) of each tap
float g_tap_w[4];
float g_level0;       // weight of level 0 against the mips
vec3 g_mip_coord;
float g_mip_lod;

// The map repeats (REPEAT, NEAREST): the sampler wraps, no integer division per lane.
ivec2 sample_texel(ivec2 out_texel, ivec2 size)
{
    uvec2 rc = textureLod(u_qmap, (vec2(out_texel) + 0.5) / vec2(size), 0.0).xy;
    return ivec2(int(rc.y), int(rc.x));
}

// st: output texel coordinates (x along columns, y along rows, down the image).
void setup_taps(vec2 st)
{
    ivec2 size = textureSize(u_qmap, 0);
    vec2 dx = dFdx(st), dy = dFdy(st);
    float lod = 0.5 * log2(max(max(dot(dx, dx), dot(dy, dy)), 1e-20));
    g_level0 = 1.0;
    if (u_filter == 2 && lod > 0.0) g_level0 = clamp(1.0 - lod / u_mip_first, 0.0, 1.0);
    g_mip_coord = vec3(st / vec2(size), 0.0);
    g_mip_lod = max(lod - u_mip_first, 0.0);
    vec2 p = st - 0.5;
    ivec2 i = ivec2(floor(p));
    vec2 f = p - floor(p);
    if (u_filter == 0) {   // nearest: the texel under the point (weights 1, 0, 0, 0)
        i = ivec2(floor(st));
        f = vec2(0.0);
    }
    g_tap[0] = sample_texel(i, size);
    g_tap[1] = sample_texel(i + ivec2(1, 0), size);
    g_tap[2] = sample_texel(i + ivec2(0, 1), size);
    g_tap[3] = sample_texel(i + ivec2(1, 1), size);
    g_tap_w[0] = (1.0 - f.x) * (1.0 - f.y);
    g_tap_w[1] = f.x * (1.0 - f.y);
    g_tap_w[2] = (1.0 - f.x) * f.y;
    g_tap_w[3] = f.x * f.y;
}

#if DECODE_DENSE

ivec2 sample_size() { return ivec2(SAMPLE_COLS, SAMPLE_ROWS); }

#else

uniform sampler2DArray u_texels;      // the sample's per-texel layers, (layer, row, col) RGBA
uniform sampler2DArray u_mips;        // the synthesized texture's layers at coarser levels

ivec2 sample_size() { return textureSize(u_texels, 0).xy; }

// One layer of raw (still quantized) per-texel data at level 0, filtered.
vec4 level0_layer(int layer)
{
    vec4 v = vec4(0.0);
    for (int t = 0; t < 4; ++t)
        v += g_tap_w[t] * texelFetch(u_texels, ivec3(g_tap[t], layer), 0);
    return v;
}

vec4 mip_layer(int layer)
{
    return textureLod(u_mips, vec3(g_mip_coord.xy, float(layer)), g_mip_lod);
}

#endif
