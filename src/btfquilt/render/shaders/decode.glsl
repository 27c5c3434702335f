// The BTF value of the filtered per-texel data for one view and several lights, mirroring
// btfquilt.render.reference. Two compressed forms (DECODE_PCA):
//   1  texel PCA: data c (M coefficients and a constant 1 for the mean) and, per view sample,
//      light tables D_v[m, c](light) = sum_j U[v, j] sum_k y_k(light) (mean | components)[m, j, k, c]
//      tabulated over the equal-area light square (bilinear): e_c = sum_i b_i sum_m c_m D_vi[m, c];
//   0  per view sample: data x_v[k, c] for each view sample (the paper's layout; a view stage
//      is expanded on the host): e_c = sum_i b_i sum_k y_k(light) x_vi[k, c].
// Then rgb = max(0, TRANSFER_SRGB ? srgb_to_linear(e) : e).
// The environment (environment.glsl) is lit through the same data and view weights.
// Needs: DECODE_DENSE, DECODE_PCA, MAX_LIGHTS, TRANSFER_SRGB, VIEW_COUNT, the ENV_ defines; for the compressed
// forms TEXEL_LAYERS, for the PCA form LIGHT_TABLE_RES, for the per-view form VIEW_LAYERS
// (layers per view sample), LIGHT_ORDER, BASIS_HSH.
// DECODE_DENSE 1: the dense sample itself (no model): the 4 taps of each of the 3 x 3 enclosing
// (view, light) images, e = sum_i sum_j b_i c_j sum_t w_t BTF[vi, lj](tap t); needs
// LIGHT_COUNT, SAMPLE_ROWS, SAMPLE_COLS, DENSE_TILES_X, DENSE_TILES_Y (tiles per atlas layer).

#include "views.glsl"
#include "texels.glsl"
#include "environment.glsl"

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

// The environment's value e (sum_k x_k L_k) over the upper hemisphere of irradiance phi: in the
// sRGB transfer domain e / phi is the lit directions' mean, decoded, times phi.
vec3 env_transfer(vec3 e, vec3 phi)
{
#if TRANSFER_SRGB
    vec3 safe = max(phi, vec3(1e-30));
    e = mix(vec3(0.0), phi * srgb_to_linear(e / safe), vec3(greaterThan(phi, vec3(0.0))));
#endif
    return max(e, 0.0);
}

#if DECODE_DENSE

uniform sampler2DArray u_dense;              // RGB16F atlas: tile v LIGHT_COUNT + l, row-major
uniform usampler2D u_light_faces;            // as u_view_faces, for the light samples
// V + L + 2 uniform vectors with u_view_dirs: fine for the UBO sets on any desktop browser
// (1024 or more), beyond WebGL2's minimum of 224 only for V + L > 200.
uniform vec3 u_light_dirs[LIGHT_COUNT + 1];  // the light samples, then the ghost

void light_weights(vec3 l, out ivec3 index, out vec3 weight)
{
    index = face_of(u_light_faces, l);
    weight = face_weights(l, u_light_dirs[index.x], u_light_dirs[index.y], u_light_dirs[index.z], index, LIGHT_COUNT);
    index = min(index, ivec3(LIGHT_COUNT - 1));
}

// The filtered value of image v LIGHT_COUNT + l at the taps.
vec3 dense_taps(int image)
{
    const int per_layer = DENSE_TILES_X * DENSE_TILES_Y;
    int layer = image / per_layer, t = image - layer * per_layer;
    ivec2 origin = ivec2(t % DENSE_TILES_X, t / DENSE_TILES_X) * ivec2(SAMPLE_COLS, SAMPLE_ROWS);
    vec3 v = vec3(0.0);
    for (int k = 0; k < 4; ++k)
        v += g_tap_w[k] * texelFetch(u_dense, ivec3(origin + g_tap[k], layer), 0).rgb;
    return v;
}

// The environment (env_q: env_texel of the frame) is not in the dense form: out_env is 0.
void btf_eval(vec3 view, vec3 lights[MAX_LIGHTS], int n, out vec3 out_e[MAX_LIGHTS], vec3 env_q, out vec3 out_env)
{
    ivec3 vi;
    vec3 vw;
    view_weights(view, vi, vw);
    out_env = vec3(0.0);
    for (int l = 0; l < MAX_LIGHTS; ++l) {
        out_e[l] = vec3(0.0);
        if (l >= n) continue;
        ivec3 li;
        vec3 lw;
        light_weights(lights[l], li, lw);
        for (int i = 0; i < 3; ++i) {
            if (vw[i] == 0.0) continue;
            for (int j = 0; j < 3; ++j)
                if (lw[j] != 0.0) out_e[l] += vw[i] * lw[j] * dense_taps(vi[i] * LIGHT_COUNT + li[j]);
        }
    }
}

#elif DECODE_PCA

uniform vec4 u_offset[TEXEL_LAYERS];   // dequantization per layer (the mean's slot: 1, 0)
uniform vec4 u_scale[TEXEL_LAYERS];
uniform sampler2DArray u_light_table;  // RGBA8, layer 3 v + c, tile m / 4 along x
uniform vec4 u_lt_offset[3 * TEXEL_LAYERS];  // its values: offset + scale * texel, per (layer g
uniform vec4 u_lt_scale[3 * TEXEL_LAYERS];   // of m, channel c) at index 3 g + c

// Writes, for each of n lights (tangent-space unit directions), the decoded value into out_e,
// and where u_env_on the environment's at the frame of texel coordinates env_q into out_env.
void btf_eval(vec3 view, vec3 lights[MAX_LIGHTS], int n, out vec3 out_e[MAX_LIGHTS], vec3 env_q, out vec3 out_env)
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
    // The tables' scale folded into the coefficients, their offset summed once per texel.
    vec4 cs[3 * TEXEL_LAYERS];
    vec3 base = vec3(0.0);
    for (int g = 0; g < TEXEL_LAYERS; ++g) {
        for (int ch = 0; ch < 3; ++ch) {
            cs[3 * g + ch] = c[g] * u_lt_scale[3 * g + ch];
            base[ch] += dot(c[g], u_lt_offset[3 * g + ch]);
        }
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
            vec3 ei = base;
            for (int g = 0; g < TEXEL_LAYERS; ++g) {
                vec2 uv = vec2((float(g) * res + q.x) / (res * float(TEXEL_LAYERS)), q.y / res);
                ei.r += dot(cs[3 * g], textureLod(u_light_table, vec3(uv, layer), 0.0));
                ei.g += dot(cs[3 * g + 1], textureLod(u_light_table, vec3(uv, layer + 1.0), 0.0));
                ei.b += dot(cs[3 * g + 2], textureLod(u_light_table, vec3(uv, layer + 2.0), 0.0));
            }
            e += vw[i] * ei;
        }
        out_e[l] = decode_transfer(e);
    }
    out_env = vec3(0.0);
    if (u_env_on == 0) return;
    vec4 ce[3 * TEXEL_LAYERS];
    vec3 env_base = vec3(0.0);
    for (int g = 0; g < TEXEL_LAYERS; ++g) {
        for (int ch = 0; ch < 3; ++ch) {
            ce[3 * g + ch] = c[g] * u_env_scale[3 * g + ch];
            env_base[ch] += dot(c[g], u_env_offset[3 * g + ch]);
        }
    }
    vec3 e = vec3(0.0);
    for (int i = 0; i < 3; ++i) {
        if (vw[i] == 0.0) continue;
        vec3 ei = env_base;
        for (int ch = 0; ch < 3; ++ch) {
            int tile = (3 * vi[i] + ch) * TEXEL_LAYERS;
            for (int g = 0; g < TEXEL_LAYERS; ++g)
                ei[ch] += dot(ce[3 * g + ch], env_fetch(tile + g, env_q));
        }
        e += vw[i] * ei;
    }
    out_env = max(e, 0.0);   // the table maps the data to linear radiance
}

#else

#include "basis.glsl"

void btf_eval(vec3 view, vec3 lights[MAX_LIGHTS], int n, out vec3 out_e[MAX_LIGHTS], vec3 env_q, out vec3 out_env)
{
    ivec3 vi;
    vec3 vw;
    view_weights(view, vi, vw);
    // The environment's coefficients, packed as the texels' layers (slot 3 k + c).
    bool env = u_env_on != 0;
    vec4 env_l[VIEW_LAYERS];
    for (int g = 0; g < VIEW_LAYERS; ++g) env_l[g] = env ? env_value(g, g, env_q) : vec4(0.0);
    vec4 env_acc[3];
    for (int a = 0; a < 3; ++a) env_acc[a] = vec4(0.0);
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
            env_acc[g % 3] += x * env_l[g];
        }
    }
    for (int l = 0; l < MAX_LIGHTS; ++l) {
        vec4 a0 = acc[3 * l], a1 = acc[3 * l + 1], a2 = acc[3 * l + 2];
        vec3 e = vec3(a0.x + a0.w + a1.z + a2.y, a0.y + a1.x + a1.w + a2.z, a0.z + a1.y + a2.x + a2.w);
        out_e[l] = decode_transfer(e);
    }
    vec4 a0 = env_acc[0], a1 = env_acc[1], a2 = env_acc[2];
    vec3 e = vec3(a0.x + a0.w + a1.z + a2.y, a0.y + a1.x + a1.w + a2.z, a0.z + a1.y + a2.x + a2.w);
    out_env = env ? env_transfer(e, env_irradiance(env_q)) : vec3(0.0);
}

#endif
