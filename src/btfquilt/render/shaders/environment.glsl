// Environment lighting through the light coefficients (btfquilt.render.environment): a table
// over tangent frames, (theta, phi) of the normal and psi of the tangent about the environment's
// up axis (theta from pole to pole), read with trilinear filtering. A tile holds 4 values per
// frame: for the per-view form the environment's coefficients L_k (slot 3 k + c, as the texels),
// for the texel-PCA form per view sample v, channel c and group g of 4 components
// sum_k G_v[m, k, c] L_k (tile (3 v + c) G + g); the last tile, the upper hemisphere's
// irradiance Phi. 8-bit, dequantized by u_env_offset + u_env_scale * texel per group (group
// 3 g + c for the PCA form, g per view; the last for Phi). Tiles of (ENV_PHI + 2) x ENV_THETA
// texels (phi wrapped by a column each side) lie ENV_TILES_X across; psi runs along the depth,
// ENV_PSI + 1 samples from 0 to 2 pi.
// Needs: ENV_THETA, ENV_PHI, ENV_PSI, ENV_GROUPS, ENV_TILES_X, ENV_TILES.

#include "common.glsl"

uniform highp sampler3D u_env;
uniform vec4 u_env_offset[ENV_GROUPS + 1];
uniform vec4 u_env_scale[ENV_GROUPS + 1];
uniform mat3 u_env_frame;   // world -> the environment's polar axes (turned by its rotation)
uniform int u_env_on;

// (theta, phi, psi) of the tangent frame with world normal n and tangent t.
vec3 env_angles(vec3 n_world, vec3 t_world)
{
    vec3 n = normalize(u_env_frame * n_world);
    vec3 t = u_env_frame * t_world;
    t = normalize(t - n * dot(n, t));
    float theta = acos(clamp(n.z, -1.0, 1.0));
    float phi = atan(n.y, n.x);
    float ct = cos(theta), st = sin(theta), cp = cos(phi), sp = sin(phi);
    vec3 e_theta = vec3(ct * cp, ct * sp, -st), e_phi = vec3(-sp, cp, 0.0);
    float psi = atan(dot(t, e_phi), dot(t, e_theta));
    return vec3(theta, mod(phi, 2.0 * BTF_PI), mod(psi, 2.0 * BTF_PI));
}

// The texel coordinates of frame angles inside a tile.
vec3 env_texel(vec3 a)
{
    return vec3(a.y * float(ENV_PHI) / (2.0 * BTF_PI) + 1.0,
                a.x * float(ENV_THETA - 1) / BTF_PI + 0.5,
                a.z * float(ENV_PSI) / (2.0 * BTF_PI) + 0.5);
}

// Tile `tile` at texel coordinates q: the normalized 8-bit values.
vec4 env_fetch(int tile, vec3 q)
{
    vec3 size = vec3(textureSize(u_env, 0));
    vec2 origin = vec2(float((tile % ENV_TILES_X) * (ENV_PHI + 2)), float((tile / ENV_TILES_X) * ENV_THETA));
    return textureLod(u_env, vec3(origin + q.xy, q.z) / size, 0.0);
}

// The value of group g of a tile, dequantized.
vec4 env_value(int tile, int g, vec3 q)
{
    return u_env_offset[g] + u_env_scale[g] * env_fetch(tile, q);
}

vec3 env_irradiance(vec3 q)
{
    return env_value(ENV_TILES - 1, ENV_GROUPS, q).rgb;
}
