// EXT_sh_radiance_transfer: run-time rotation of band 0-2 SH coefficients by a 3x3 rotation
// matrix, GLSL ES 3.00 (a function library; no #version line). Spec README "Run-time
// rotation", eq. (19)-(20). Exact for any rotation; same convention as src/math/rotate.rs and
// the three.js plugin's setRotation: the result represents the rotated environment
// L'(w) = L(R^-1 w), R a rotation in glTF axes (GLSL mat3: R[j] is column j).
//
// Band 0 is invariant. Band 1 is a linear function C v.w with v = (-L_1, L_2, -L_3) (glTF X, Y, Z),
// so v' = R v. Band 2 is a traceless quadratic form w^T Q w,
//     Q_xx = -c3 L_6 - c4 L_8,  Q_yy = 2 c3 L_6,  Q_zz = -c3 L_6 + c4 L_8,
//     Q_xz = c2 L_4 / 2,  Q_xy = -c2 L_5 / 2,  Q_yz = -c2 L_7 / 2,
// so Q' = R Q R^T and L_4 = 2 Q'_xz / c2, L_5 = -2 Q'_xy / c2, L_7 = -2 Q'_yz / c2,
// L_6 = Q'_yy / (2 c3), L_8 = (Q'_zz - Q'_xx) / (2 c4);  c2 = sqrt(15/pi)/2,
// c3 = sqrt(5/pi)/4, c4 = sqrt(15/pi)/4.

// Band 2 of one channel, c = (L_4, L_5, L_6, L_7, L_8).
void shRotateBand2(mat3 R, inout float c[5]) {
    const float c2 = 1.0925484305920792;
    const float c3 = 0.31539156525252005;
    const float c4 = 0.5462742152960396;
    float qxx = -c3 * c[2] - c4 * c[4];
    float qyy = 2.0 * c3 * c[2];
    float qzz = -c3 * c[2] + c4 * c[4];
    float qxz = 0.5 * c2 * c[0];
    float qxy = -0.5 * c2 * c[1];
    float qyz = -0.5 * c2 * c[3];
    mat3 Q = mat3(qxx, qxy, qxz,
                  qxy, qyy, qyz,
                  qxz, qyz, qzz);
    mat3 P = R * Q * transpose(R);
    c[0] = 2.0 * P[2][0] / c2;
    c[1] = -2.0 * P[1][0] / c2;
    c[2] = P[1][1] / (2.0 * c3);
    c[3] = -2.0 * P[2][1] / c2;
    c[4] = (P[2][2] - P[0][0]) / (2.0 * c4);
}

// Rotates RGB coefficients sh[0..8] in place: sh becomes the coefficients of L(R^-1 w).
void shRotate3(mat3 R, inout vec3 sh[9]) {
    // Band 1: rows of V are channels, columns glTF X, Y, Z; v'_ch = R v_ch  =>  V' = V R^T.
    mat3 V = mat3(-sh[1], sh[2], -sh[3]) * transpose(R);
    sh[1] = -V[0];
    sh[2] = V[1];
    sh[3] = -V[2];
    for (int ch = 0; ch < 3; ch++) {
        float c[5];
        for (int k = 0; k < 5; k++) {
            c[k] = sh[4 + k][ch];
        }
        shRotateBand2(R, c);
        for (int k = 0; k < 5; k++) {
            sh[4 + k][ch] = c[k];
        }
    }
}
