// View interpolation: the 3 view samples enclosing a tangent-space view direction and their
// barycentric weights, mirroring btfquilt.render.reference.view_weights. The face comes from a
// lookup texture over the equal-area square (nearest cell); the weights are computed exactly in
// the gnomonic projection of that face, clipped at 0, with the ghost south pole (index
// VIEW_COUNT, closing the hull below the lowest ring) given weight 0. Needs: VIEW_COUNT. The
// dense form interpolates its lights the same way (light_weights in decode.glsl).

#include "hemisphere.glsl"

uniform usampler2D u_view_faces;             // RGBA16UI: 3 view indices (+ 0)
uniform vec3 u_view_dirs[VIEW_COUNT + 1];    // the view samples, then the ghost (0, 0, -1)

// The 3 vertices of the face of a lookup table holding unit direction v.
ivec3 face_of(usampler2D faces, vec3 v)
{
    ivec2 res = textureSize(faces, 0);
    ivec2 cell = clamp(ivec2(hemisphere_to_square(v) * vec2(res)), ivec2(0), res - 1);
    return ivec3(texelFetch(faces, cell, 0).xyz);
}

// Barycentric weights of v in the face (a, b, c) with indices `index`, the ghost `count` dropped.
vec3 face_weights(vec3 v, vec3 a, vec3 b, vec3 c, ivec3 index, int count)
{
    vec3 w = vec3(dot(v, cross(b, c)), dot(v, cross(c, a)), dot(v, cross(a, b))) / dot(a, cross(b, c));
    w = max(w, 0.0) * vec3(notEqual(index, ivec3(count)));
    return w / max(w.x + w.y + w.z, 1e-20);
}

void view_weights(vec3 v, out ivec3 index, out vec3 weight)
{
    v = normalize(v);
    index = face_of(u_view_faces, v);
    weight = face_weights(v, u_view_dirs[index.x], u_view_dirs[index.y], u_view_dirs[index.z], index, VIEW_COUNT);
    index = min(index, ivec3(VIEW_COUNT - 1));   // the ghost's slot (weight 0) stays fetchable
}
