// The BTF program, fragment stage: the Quilting Map lookup and filtering (texels.glsl), the
// decode for this view and each light (decode.glsl), inverse-square point lights, then the
// display transform. u_output selects what is written: 0 display sRGB, 1 linear radiance, 2 the
// inputs of the decode (st, lod) for tests, 3 the tangent-space view vector, 4 the first light's,
// 5 the frame's angles for the environment (environment.glsl). With u_env_on the environment
// adds its light to the point lights' (of which there may be none).
// u_overlay: 0 none, 1 the Quilting Map as false colour, 2 the seam map.
// u_fill_color (the viewer's fill light; zero, none, elsewhere): a light below a point's horizon
// is replaced there by a light from the camera's direction of this irradiance (per light).

#include "decode.glsl"
#include "tonemap.glsl"

in vec2 v_uv;
in vec3 v_view_ts;
in vec3 v_light_ts[MAX_LIGHTS];
in vec3 v_normal;
in vec3 v_tangent;

uniform int u_light_count;
uniform vec3 u_light_color[MAX_LIGHTS];   // colour times intensity
uniform int u_output;
uniform int u_overlay;
uniform vec3 u_fill_color[MAX_LIGHTS];

out vec4 frag_color;

// A seam: the output texel's right or lower neighbour is not the sample texel's neighbour.
bool on_seam(vec2 st)
{
    ivec2 size = textureSize(u_qmap, 0);
    ivec2 p = ivec2(floor(st));
    ivec2 s = sample_texel(p, size);
    return sample_texel(p + ivec2(1, 0), size) != s + ivec2(1, 0)
        || sample_texel(p + ivec2(0, 1), size) != s + ivec2(0, 1);
}

void main()
{
    ivec2 size = textureSize(u_qmap, 0);
    vec2 st = vec2(v_uv.x, 1.0 - v_uv.y) * vec2(size);   // rows run down the image
    setup_taps(st);
    if (u_output == 2) {
        vec2 d = vec2(length(dFdx(st)), length(dFdy(st)));
        frag_color = vec4(st, d);
        return;
    }
    if (u_output == 3) { frag_color = vec4(v_view_ts, 1.0); return; }
    if (u_output == 4) { frag_color = vec4(v_light_ts[0], 1.0); return; }
    vec3 angles = env_angles(v_normal, v_tangent);
    if (u_output == 5) { frag_color = vec4(angles, 1.0); return; }

    vec3 lights[MAX_LIGHTS];
    int n = min(u_light_count, MAX_LIGHTS);
    vec3 toward_camera = normalize(v_view_ts);
    for (int l = 0; l < MAX_LIGHTS; ++l) {
        vec3 d = normalize(v_light_ts[l]);
        lights[l] = d.z > 0.0 ? d : toward_camera;   // below the horizon: the fill's direction
    }
    vec3 e[MAX_LIGHTS];
    vec3 env;
    btf_eval(v_view_ts, lights, n, e, env_texel(angles), env);
    vec3 radiance = env;
    for (int l = 0; l < MAX_LIGHTS; ++l) {
        if (l >= n) continue;
        if (v_light_ts[l].z > 0.0) radiance += u_light_color[l] * e[l] / dot(v_light_ts[l], v_light_ts[l]);
        else if (u_fill_color[l] != vec3(0.0)) radiance += u_fill_color[l] * e[l];   // below: the fill
    }
    if (u_output == 1) { frag_color = vec4(radiance, 1.0); return; }
    vec3 c = tonemap(radiance);
    if (u_overlay == 1) {
        ivec2 s = sample_texel(ivec2(floor(st)), size);
        c = vec3(vec2(s) / vec2(sample_size()), 0.5);
    } else if (u_overlay == 2 && on_seam(st)) {
        c = mix(c, vec3(1.0, 0.1, 0.1), 0.8);
    }
    frag_color = vec4(c, 1.0);
}
