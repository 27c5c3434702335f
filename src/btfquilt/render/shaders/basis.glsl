// Light basis: real orthonormal SH or hemispherical harmonics (HSH), mirroring
// btfquilt.compress.sh / hsh / _legendre term by term. Index k = l (l + 1) + m, no
// Condon-Shortley phase. Needs: LIGHT_ORDER (n, n*n functions), BASIS_HSH (0 or 1).

#define BASIS_COUNT (LIGHT_ORDER * LIGHT_ORDER)
#include "common.glsl"

void basis_eval(vec3 d, out float y[BASIS_COUNT])
{
    d = normalize(d);
#if BASIS_HSH
    float z = clamp(d.z, 0.0, 1.0);
    float tm = 2.0 * sqrt(z / (1.0 + z));   // sin(theta')^m = tm^m sin(theta)^m
    float x = tm * d.x, yy = tm * d.y, t = 2.0 * z - 1.0, area = 2.0 * BTF_PI;
#else
    float x = d.x, yy = d.y, t = d.z, area = 4.0 * BTF_PI;
#endif
    float cm = 1.0, sm = 0.0;   // Re, Im of (x + i y)^m
    float qmm = 1.0;            // Q_m^m = (2m - 1)!!
    float rmm = 1.0;            // (l - m)! / (l + m)! at l = m, i.e. 1 / (2m)!
    for (int m = 0; m < LIGHT_ORDER; ++m) {
        if (m > 0) {
            float c2 = x * cm - yy * sm;
            sm = x * sm + yy * cm;
            cm = c2;
            qmm *= float(2 * m - 1);
            rmm /= float(2 * m - 1) * float(2 * m);
        }
        float q2 = 0.0, q1 = 0.0, ratio = rmm;
        for (int l = m; l < LIGHT_ORDER; ++l) {
            float q;
            if (l == m) q = qmm;
            else if (l == m + 1) q = float(2 * m + 1) * t * qmm;
            else q = (float(2 * l - 1) * t * q1 - float(l + m - 1) * q2) / float(l - m);
            if (l > m) ratio *= float(l - m) / float(l + m);
            float k = sqrt(float(2 * l + 1) / area * ratio) * q;
            if (m == 0) {
                y[l * (l + 1)] = k;
            } else {
                y[l * (l + 1) + m] = 1.41421356237 * k * cm;
                y[l * (l + 1) - m] = 1.41421356237 * k * sm;
            }
            q2 = q1;
            q1 = q;
        }
    }
}
