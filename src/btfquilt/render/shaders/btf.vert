// The BTF program, vertex stage: world position, the tangent frame, and per point light the
// tangent-space vector to the light (its length gives the inverse-square falloff); the view
// vector likewise; the world normal and tangent for the environment. Needs: MAX_LIGHTS.

in vec3 a_position;
in vec3 a_normal;
in vec4 a_tangent;   // xyz along u, w = handedness: bitangent (along v) = w cross(n, t)
in vec2 a_uv;

uniform mat4 u_model;
uniform mat4 u_view_proj;
uniform mat3 u_normal_matrix;
uniform vec3 u_camera;
uniform vec3 u_light_pos[MAX_LIGHTS];
uniform int u_light_count;
uniform vec2 u_uv_scale;

out vec2 v_uv;
out vec3 v_view_ts;
out vec3 v_light_ts[MAX_LIGHTS];
out vec3 v_normal;    // world: the frame the environment is turned into
out vec3 v_tangent;

void main()
{
    vec4 world = u_model * vec4(a_position, 1.0);
    vec3 n = normalize(u_normal_matrix * a_normal);
    vec3 t = mat3(u_model) * a_tangent.xyz;
    t = normalize(t - n * dot(n, t));
    vec3 b = a_tangent.w * cross(n, t);
    mat3 to_tangent = transpose(mat3(t, b, n));
    v_view_ts = to_tangent * (u_camera - world.xyz);
    for (int l = 0; l < MAX_LIGHTS; ++l)
        v_light_ts[l] = l < u_light_count ? to_tangent * (u_light_pos[l] - world.xyz) : vec3(0.0, 0.0, 1.0);
    v_normal = n;
    v_tangent = t;
    v_uv = a_uv * u_uv_scale;
    gl_Position = u_view_proj * world;
}
