// EXT_sh_radiance_transfer: closed-form SH projections of analytic lights, bands 0-2, WGSL
// (a function library). Same math, names and order as sh_lights.glsl; mirrors
// src/math/lights.rs. Spec README "Dynamic lights", eq. (15)-(18).
//
//     var env = u.env;                                   // L_i of environments[e]
//     sh_add_directional3(&env, sun_dir, sun_irradiance);
//     sh_add_sphere3(&env, lamp_pos - pos, distance(lamp_pos, pos), lamp_radius, lamp_radiance);
//
// c_lm = 2*pi * I_l * y_lm(d) * rgb, I_l = integral of P_l over the light's profile (16).

// y_0..y_8 at unit direction d (glTF X, Y, Z; spec/conventions.md).
fn sh_basis3(d: vec3<f32>) -> array<f32, 9> {
    return array<f32, 9>(
        0.28209479177387814,
        -0.4886025119029199 * d.x,
        0.4886025119029199 * d.y,
        -0.4886025119029199 * d.z,
        1.0925484305920792 * d.x * d.z,
        -1.0925484305920792 * d.x * d.y,
        0.31539156525252005 * (3.0 * d.y * d.y - 1.0),
        -1.0925484305920792 * d.y * d.z,
        0.5462742152960396 * (d.z * d.z - d.x * d.x));
}

// Adds the zonal profile zk = 2*pi*(I_0, I_1, I_2) about direction dir, times rgb: eq. (16).
fn sh_add_zonal3(sh: ptr<function, array<vec3<f32>, 9>>, dir: vec3<f32>, zk: vec3<f32>,
                 rgb: vec3<f32>) {
    let y = sh_basis3(normalize(dir));
    (*sh)[0] += (zk.x * y[0]) * rgb;
    (*sh)[1] += (zk.y * y[1]) * rgb;
    (*sh)[2] += (zk.y * y[2]) * rgb;
    (*sh)[3] += (zk.y * y[3]) * rgb;
    (*sh)[4] += (zk.z * y[4]) * rgb;
    (*sh)[5] += (zk.z * y[5]) * rgb;
    (*sh)[6] += (zk.z * y[6]) * rgb;
    (*sh)[7] += (zk.z * y[7]) * rgb;
    (*sh)[8] += (zk.z * y[8]) * rgb;
}

// 2*pi*(I_0, I_1, I_2) of a cap of half-angle a given cos a and sin a (sin a >= 0).
fn sh_cap_zonal3(cos_a: f32, sin_a: f32) -> vec3<f32> {
    let s2 = sin_a * sin_a;
    let i0 = select(1.0 - cos_a, s2 / (1.0 + cos_a), cos_a >= 0.0);
    return 6.283185307179586 * vec3<f32>(i0, 0.5 * s2, 0.5 * cos_a * s2);
}

// Directional light: irradiance E (at normal incidence) arriving from dir: c_i = E y_i(d). (15)
fn sh_add_directional3(sh: ptr<function, array<vec3<f32>, 9>>, dir: vec3<f32>,
                       irradiance: vec3<f32>) {
    var y = sh_basis3(normalize(dir));
    for (var i = 0; i < 9; i++) {
        (*sh)[i] += y[i] * irradiance;
    }
}

// Cone light: constant radiance on the cap of half_angle radians (clamped to [0, pi]). (16)
fn sh_add_cone3(sh: ptr<function, array<vec3<f32>, 9>>, dir: vec3<f32>, half_angle: f32,
                radiance: vec3<f32>) {
    let a = clamp(half_angle, 0.0, 3.141592653589793);
    sh_add_zonal3(sh, dir, sh_cap_zonal3(cos(a), sin(a)), radiance);
}

// Soft spot: 1 within `inner` radians, smoothstep in cos(theta) to 0 at `outer` (swapped if
// given the other way round); the edge adds 2*pi * w * (e_0, e_1, e_2), w = cos(inner) -
// cos(outer), e_0 = 1/2, e_1 = co/2 + 7w/20, e_2 = (3 (co^2/2 + 7 co w/10 + 4 w^2/15) - 1/2)/2. (17)
fn sh_add_spot3(sh: ptr<function, array<vec3<f32>, 9>>, dir: vec3<f32>, inner: f32, outer: f32,
                radiance: vec3<f32>) {
    let lo = clamp(min(inner, outer), 0.0, 3.141592653589793);
    let hi = clamp(max(inner, outer), 0.0, 3.141592653589793);
    var zk = sh_cap_zonal3(cos(lo), sin(lo));
    let ci = cos(lo);
    let co = cos(hi);
    let w = ci - co;
    if (w > 0.0) {
        let e0 = 0.5;
        let e1 = 0.5 * co + 0.35 * w;
        let e2 = 0.5 * (3.0 * (0.5 * co * co + 0.7 * co * w + (4.0 / 15.0) * w * w) - 0.5);
        zk += 6.283185307179586 * w * vec3<f32>(e0, e1, e2);
    }
    sh_add_zonal3(sh, dir, zk, radiance);
}

// Spherical area light of `radius` whose centre is `dist` away along dir, uniform radiance:
// the cap sin a = radius/dist (the whole sphere when dist <= radius). (18)
fn sh_add_sphere3(sh: ptr<function, array<vec3<f32>, 9>>, dir: vec3<f32>, dist: f32, radius: f32,
                  radiance: vec3<f32>) {
    var sin_a = 0.0;
    var cos_a = -1.0;
    if (dist > radius) {
        sin_a = radius / dist;
        cos_a = sqrt(max(1.0 - sin_a * sin_a, 0.0));
    }
    sh_add_zonal3(sh, dir, sh_cap_zonal3(cos_a, sin_a), radiance);
}
