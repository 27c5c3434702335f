// The BTF value of the filtered per-texel data for one view and several lights, mirroring
// btfquilt.render.reference. Two forms (DECODE_PCA):
//   1  texel PCA: data c (M coefficients and a constant 1 for the mean) and, per view sample,
//      light tables D_v[m, c](light) = sum_j U[v, j] sum_k y_k(light) (mean | components)[m, j, k, c]
//      tabulated over the equal-area light square (bilinear): e_c = sum_i b_i sum_m c_m D_vi[m, c];
//   0  per view sample: data x_v[k, c] for each view sample (the paper's layout; a view stage
//      is expanded on the host): e_c = sum_i b_i sum_k y_k(light) x_vi[k, c].
// Then rgb = max(0, TRANSFER_SRGB ? srgb_to_linear(e) : e).
// Needs: DECODE_PCA, TEXEL_LAYERS, MAX_LIGHTS, TRANSFER_SRGB, VIEW_COUNT; for the PCA form
// LIGHT_TABLE_RES; for the per-view form VIEW_LAYERS (layers per view sample), LIGHT_ORDER, BASIS_HSH.

#include "views.glsl"
#include "texels.glsl"

vec3 srgb_to_linear(vec3 s)
{
    return mix(s / 12.92, pow((max(s, 0.0) + 0.055) / 1.055, vec3(2.4)), vec3(greaterThan(s, vec3(0.04045))));
}

vec3 decode_transfer(vec3 e)
{
#if TRANSFER_SRGB
    e = srgb_to_linear(e);
#endif
    return max(e, 0.0);
}

#if DECODE_PCA

uniform vec4 u_offset[TEXEL_LAYERS];   // dequantization per layer (the mean's slot: 1, 0)
uniform vec4 u_scale[TEXEL_LAYERS];
uniform sampler2DArray u_light_table;  // RGBA16F, layer 3 v + c, tile m / 4 along x

// Writes, for each of n lights (tangent-space unit directions), the decoded value into out_e.
void btf_eval(vec3 view, vec3 lights[MAX_LIGHTS], int n, out vec3 out_e[MAX_LIGHTS])
{
    ivec3 vi;
    vec3 vw;
    view_weights(view, vi, vw);
    vec4 c[TEXEL_LAYERS];
    for (int g = 0; g < TEXEL_LAYERS; ++g) {
        c[g] = vec4(0.0);
        if (g_level0 > 0.0) c[g] += g_level0 * (u_offset[g] + u_scale[g] * level0_layer(g));
        if (g_level0 < 1.0) c[g] += (1.0 - g_level0) * mip_layer(g);
    }
    float res = float(LIGHT_TABLE_RES);
    for (int l = 0; l < MAX_LIGHTS; ++l) {
        out_e[l] = vec3(0.0);
        if (l >= n) continue;
        vec2 q = clamp(hemisphere_to_square(lights[l]) * res, 0.5, res - 0.5);
        vec3 e = vec3(0.0);
        for (int i = 0; i < 3; ++i) {
            if (vw[i] == 0.0) continue;
            float layer = float(3 * vi[i]);
            vec3 ei = vec3(0.0);
            for (int g = 0; g < TEXEL_LAYERS; ++g) {
                vec2 uv = vec2((float(g) * res + q.x) / (res * float(TEXEL_LAYERS)), q.y / res);
                ei.r += dot(c[g], textureLod(u_light_table, vec3(uv, layer), 0.0));
                ei.g += dot(c[g], textureLod(u_light_table, vec3(uv, layer + 1.0), 0.0));
                ei.b += dot(c[g], textureLod(u_light_table, vec3(uv, layer + 2.0), 0.0));
            }
            e += vw[i] * ei;
        }
        out_e[l] = decode_transfer(e);
    }
}

#else

#include "basis.glsl"

void btf_eval(vec3 view, vec3 lights[MAX_LIGHTS], int n, out vec3 out_e[MAX_LIGHTS])
{
    ivec3 vi;
    vec3 vw;
    view_weights(view, vi, vw);
    // Per light and layer, the basis value of each of the layer's 4 channels (k = channel / 3).
    vec4 y4[MAX_LIGHTS * VIEW_LAYERS];
    for (int l = 0; l < MAX_LIGHTS; ++l) {
        if (l >= n) continue;
        float y[BASIS_COUNT];
        basis_eval(lights[l], y);
        for (int g = 0; g < VIEW_LAYERS; ++g) {
            ivec4 k = min((4 * g + ivec4(0, 1, 2, 3)) / 3, BASIS_COUNT - 1);
            y4[l * VIEW_LAYERS + g] = vec4(y[k.x], y[k.y], y[k.z], y[k.w]);
        }
    }
    // Channel c of slot s in layer g is (g + s) % 3: accumulate by the phase g % 3.
    vec4 acc[3 * MAX_LIGHTS];
    for (int a = 0; a < 3 * MAX_LIGHTS; ++a) acc[a] = vec4(0.0);
    for (int i = 0; i < 3; ++i) {
        if (vw[i] == 0.0) continue;
        for (int g = 0; g < VIEW_LAYERS; ++g) {
            int layer = vi[i] * VIEW_LAYERS + g;
            vec4 x = vec4(0.0);
            if (g_level0 > 0.0) x += g_level0 * level0_layer(layer);
            if (g_level0 < 1.0) x += (1.0 - g_level0) * mip_layer(layer);
            x *= vw[i];
            for (int l = 0; l < MAX_LIGHTS; ++l)
                if (l < n) acc[3 * l + g % 3] += x * y4[l * VIEW_LAYERS + g];
        }
    }
    for (int l = 0; l < MAX_LIGHTS; ++l) {
        vec4 a0 = acc[3 * l], a1 = acc[3 * l + 1], a2 = acc[3 * l + 2];
        vec3 e = vec3(a0.x + a0.w + a1.z + a2.y, a0.y + a1.x + a1.w + a2.z, a0.z + a1.y + a2.x + a2.w);
        out_e[l] = decode_transfer(e);
    }
}

#endif
