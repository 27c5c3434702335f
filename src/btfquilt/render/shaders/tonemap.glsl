// Display: exposure, tone mapping and the sRGB encoding, mirroring btfquilt.color and
// btfquilt.render.reference.display.

uniform float u_exposure;   // linear multiplier
uniform int u_tonemap;      // 0 clip, 1 Reinhard, 2 ACES (Narkowicz's fit)

vec3 linear_to_srgb(vec3 c)
{
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, vec3(greaterThan(c, vec3(0.0031308))));
}

vec3 tonemap(vec3 c)
{
    c *= u_exposure;
    if (u_tonemap == 1) c = c / (1.0 + c);
    else if (u_tonemap == 2) c = (c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14);
    return linear_to_srgb(c);
}
