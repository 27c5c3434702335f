// The environment behind the object: the camera's ray through each pixel looked up in the
// equirectangular map (row 0 up, columns from the polar x axis, as environment.glsl's frame),
// then the display transform of the object's pixels.

#include "common.glsl"
#include "tonemap.glsl"

in vec2 v_ndc;

uniform mat4 u_inv_view_proj;
uniform mat3 u_env_frame;
uniform sampler2D u_env_map;   // linear radiance times the environment's intensity

out vec4 frag_color;

void main()
{
    vec4 near = u_inv_view_proj * vec4(v_ndc, -1.0, 1.0);
    vec4 far = u_inv_view_proj * vec4(v_ndc, 1.0, 1.0);
    vec3 d = normalize(u_env_frame * (far.xyz / far.w - near.xyz / near.w));
    float theta = acos(clamp(d.z, -1.0, 1.0));
    float phi = mod(atan(d.y, d.x), 2.0 * BTF_PI);
    vec3 radiance = textureLod(u_env_map, vec2(phi / (2.0 * BTF_PI), theta / BTF_PI), 0.0).rgb;
    frag_color = vec4(tonemap(radiance), 1.0);
}
