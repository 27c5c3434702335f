// Equal-area map of the upper hemisphere onto [0, 1]^2 (Lambert, then the concentric map),
// mirroring btfquilt.directions.hemisphere_to_square. Directions below the horizon map to the edge.

#include "common.glsl"

vec2 hemisphere_to_square(vec3 d)
{
    d = normalize(d);
    float r = sqrt(clamp(1.0 - d.z, 0.0, 1.0));
    float rho = length(d.xy);
    vec2 p = rho > 0.0 ? d.xy / rho * r : vec2(0.0);
    float sx = p.x < 0.0 ? -1.0 : 1.0;
    float sy = p.y < 0.0 ? -1.0 : 1.0;
    vec2 ab;
    if (abs(p.x) >= abs(p.y))
        ab = vec2(sx * r, atan(sx * p.y, abs(p.x)) * 4.0 * sx * r / BTF_PI);
    else
        ab = vec2((BTF_PI / 2.0 - atan(abs(p.y), sy * p.x)) * 4.0 * sy * r / BTF_PI, sy * r);
    return (ab + 1.0) * 0.5;
}
