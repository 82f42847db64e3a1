// EXT_sh_radiance_transfer: run-time rotation of band 0-2 SH coefficients by a 3x3 rotation
// matrix, WGSL (a function library). Same math as sh_rotate.glsl (spec README "Run-time
// rotation", eq. (19)-(20)): the result represents L'(w) = L(R^-1 w), R a rotation in glTF axes
// (r[j] is column j). Band 1: v = (-L_1, L_2, -L_3), v' = R v. Band 2: the traceless quadratic
// form Q (see sh_rotate.glsl), Q' = R Q R^T.

// Band 2 of one channel, c = (L_4, L_5, L_6, L_7, L_8).
fn sh_rotate_band2(r: mat3x3<f32>, c: array<f32, 5>) -> array<f32, 5> {
    let c2 = 1.0925484305920792;
    let c3 = 0.31539156525252005;
    let c4 = 0.5462742152960396;
    let qxx = -c3 * c[2] - c4 * c[4];
    let qyy = 2.0 * c3 * c[2];
    let qzz = -c3 * c[2] + c4 * c[4];
    let qxz = 0.5 * c2 * c[0];
    let qxy = -0.5 * c2 * c[1];
    let qyz = -0.5 * c2 * c[3];
    let q = mat3x3<f32>(qxx, qxy, qxz,
                        qxy, qyy, qyz,
                        qxz, qyz, qzz);
    let p = r * q * transpose(r);
    return array<f32, 5>(
        2.0 * p[2][0] / c2,
        -2.0 * p[1][0] / c2,
        p[1][1] / (2.0 * c3),
        -2.0 * p[2][1] / c2,
        (p[2][2] - p[0][0]) / (2.0 * c4));
}

// Rotates RGB coefficients sh[0..8] in place: sh becomes the coefficients of L(R^-1 w).
fn sh_rotate3(r: mat3x3<f32>, sh: ptr<function, array<vec3<f32>, 9>>) {
    // Band 1: rows of v are channels, columns glTF X, Y, Z; V' = V R^T.
    let v = mat3x3<f32>(-(*sh)[1], (*sh)[2], -(*sh)[3]) * transpose(r);
    (*sh)[1] = -v[0];
    (*sh)[2] = v[1];
    (*sh)[3] = -v[2];
    var rr = sh_rotate_band2(r, array<f32, 5>((*sh)[4].x, (*sh)[5].x, (*sh)[6].x, (*sh)[7].x, (*sh)[8].x));
    var gg = sh_rotate_band2(r, array<f32, 5>((*sh)[4].y, (*sh)[5].y, (*sh)[6].y, (*sh)[7].y, (*sh)[8].y));
    var bb = sh_rotate_band2(r, array<f32, 5>((*sh)[4].z, (*sh)[5].z, (*sh)[6].z, (*sh)[7].z, (*sh)[8].z));
    for (var k = 0; k < 5; k++) {
        (*sh)[4 + k] = vec3<f32>(rr[k], gg[k], bb[k]);
    }
}
