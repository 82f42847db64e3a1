// EXT_sh_radiance_transfer: closed-form SH projections of analytic lights, bands 0-2, GLSL ES 3.00
// (a function library: include it in a vertex or fragment shader; no #version line).
// Mirrors src/math/lights.rs (D3DX SHEvalDirectionalLight / SHEvalConeLight /
// SHEvalSphericalLight style); spec README "Dynamic lights", eq. (15)-(18).
//
// Projection is linear, so an engine adds moving lights to the baked environment every frame:
//     vec3 env[9] = uSHEnv;                     // L_i of environments[e]
//     shAddDirectional3(env, sunDir, sunIrradiance);
//     shAddSphere3(env, lampPos - vertexPos, lampRadius, lampRadiance); // dir unnormalised ok
// and shades with sum_i env[i] * g_i as usual (sh_transfer.glsl).
//
// A light symmetric about its unit direction d has coefficients
//     c_lm = 2*pi * I_l * y_lm(d) * rgb,     I_l = integral of P_l(t) dt over its profile,  (16)
// e.g. a cap of half-angle a (constant radiance): I_0 = 1 - cos a, I_1 = sin^2 a / 2,
// I_2 = cos a sin^2 a / 2 (written without cancellation for small a, e.g. the sun).
// Basis y_i, i = l(l+1)+m, glTF axes (spec/conventions.md): real SH, Condon-Shortley phase,
// polar axis +Y.

// y_0..y_8 at unit direction d (glTF X, Y, Z).
void shBasis3(vec3 d, out float y[9]) {
    y[0] = 0.28209479177387814;
    y[1] = -0.4886025119029199 * d.x;
    y[2] = 0.4886025119029199 * d.y;
    y[3] = -0.4886025119029199 * d.z;
    y[4] = 1.0925484305920792 * d.x * d.z;
    y[5] = -1.0925484305920792 * d.x * d.y;
    y[6] = 0.31539156525252005 * (3.0 * d.y * d.y - 1.0);
    y[7] = -1.0925484305920792 * d.y * d.z;
    y[8] = 0.5462742152960396 * (d.z * d.z - d.x * d.x);
}

// Adds the zonal profile zk = 2*pi*(I_0, I_1, I_2) about direction dir, times rgb: eq. (16).
void shAddZonal3(inout vec3 sh[9], vec3 dir, vec3 zk, vec3 rgb) {
    float y[9];
    shBasis3(normalize(dir), y);
    sh[0] += (zk.x * y[0]) * rgb;
    sh[1] += (zk.y * y[1]) * rgb;
    sh[2] += (zk.y * y[2]) * rgb;
    sh[3] += (zk.y * y[3]) * rgb;
    sh[4] += (zk.z * y[4]) * rgb;
    sh[5] += (zk.z * y[5]) * rgb;
    sh[6] += (zk.z * y[6]) * rgb;
    sh[7] += (zk.z * y[7]) * rgb;
    sh[8] += (zk.z * y[8]) * rgb;
}

// 2*pi*(I_0, I_1, I_2) of a cap of half-angle a given cos a and sin a (sin a >= 0).
vec3 shCapZonal3(float cosA, float sinA) {
    float s2 = sinA * sinA;
    float i0 = cosA >= 0.0 ? s2 / (1.0 + cosA) : 1.0 - cosA;
    return 6.283185307179586 * vec3(i0, 0.5 * s2, 0.5 * cosA * s2);
}

// Directional light: irradiance E (at normal incidence) arriving from dir: c_i = E y_i(d). (15)
void shAddDirectional3(inout vec3 sh[9], vec3 dir, vec3 irradiance) {
    float y[9];
    shBasis3(normalize(dir), y);
    for (int i = 0; i < 9; i++) {
        sh[i] += y[i] * irradiance;
    }
}

// Cone light: constant radiance on the cap of halfAngle radians (clamped to [0, pi]) about dir. (16)
void shAddCone3(inout vec3 sh[9], vec3 dir, float halfAngle, vec3 radiance) {
    float a = clamp(halfAngle, 0.0, 3.141592653589793);
    shAddZonal3(sh, dir, shCapZonal3(cos(a), sin(a)), radiance);
}

// Soft spot: radiance within `inner` radians of dir, smoothstep in cos(theta) down to 0 at
// `outer` (swapped if given the other way round). The edge adds 2*pi * w * (e_0, e_1, e_2),
// w = cos(inner) - cos(outer), with the smoothstep moments 1/2, 7/20, 4/15:          (17)
//     e_0 = 1/2,  e_1 = co/2 + 7w/20,  e_2 = (3 (co^2/2 + 7 co w/10 + 4 w^2/15) - 1/2) / 2.
void shAddSpot3(inout vec3 sh[9], vec3 dir, float inner, float outer, vec3 radiance) {
    float lo = clamp(min(inner, outer), 0.0, 3.141592653589793);
    float hi = clamp(max(inner, outer), 0.0, 3.141592653589793);
    vec3 zk = shCapZonal3(cos(lo), sin(lo));
    float ci = cos(lo);
    float co = cos(hi);
    float w = ci - co;
    if (w > 0.0) {
        float e0 = 0.5;
        float e1 = 0.5 * co + 0.35 * w;
        float e2 = 0.5 * (3.0 * (0.5 * co * co + 0.7 * co * w + (4.0 / 15.0) * w * w) - 0.5);
        zk += 6.283185307179586 * w * vec3(e0, e1, e2);
    }
    shAddZonal3(sh, dir, zk, radiance);
}

// Spherical area light: a sphere of `radius` whose centre is `dist` away along dir, uniform
// radiance: the cap sin a = radius/dist (the whole sphere when dist <= radius).          (18)
void shAddSphere3(inout vec3 sh[9], vec3 dir, float dist, float radius, vec3 radiance) {
    float sinA = 0.0;
    float cosA = -1.0;
    if (dist > radius) {
        sinA = radius / dist;
        cosA = sqrt(max(1.0 - sinA * sinA, 0.0));
    }
    shAddZonal3(sh, dir, shCapZonal3(cosA, sinA), radiance);
}
