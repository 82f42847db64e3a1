#version 300 es
// EXT_sh_radiance_transfer: reference vertex shader, GLSL ES 3.00 (WebGL2), 3 bands (9 coefficients).
//
// Computes the vertex radiance for albedo 1 (spec README, eq. 9 and 25):
//     vRadiance = sum_i L_i * g_i + sum_j E_j * t_j,   i = 0 .. n*n - 1,  index i = l(l+1)+m
// L_i : environment coefficients, extensions.EXT_sh_radiance_transfer.environments[e].coefficients (RGB)
// g_i : this vertex's transfer, unpacked from the primitive's attributes (spec README, eq. 10):
//     "texcoord" packing: g_i = component (i mod 2) of attributes[i / 2]   (VEC2 float TEXCOORD_k)
//     "custom"   packing: g_i = component (i mod 4) of attributes[i / 4]   (VEC4 float _SH_TRANSFER_k)
// t_j : the transfer of baked light j (the primitive's `lights[j]`, spec README "Lights", eq. 24),
//       value channels*n*n + j of the same packing rule; E_j = uSHLights[j], the irradiance of
//       environments[lights[j].environment].lights[lights[j].light] while that environment is
//       shown unrotated, else 0 (a baked light MUST NOT shine in another or a rotated
//       environment), and 0 for a slot the primitive does not have (its component is 0 too).
//       With 3 bands one light value fits the "texcoord" attributes (t4.y) and the RGB ones
//       (s6.w), three fit "custom" (s2.yzw); more lights take further attributes.
// The fragment shader multiplies the interpolated vRadiance by the material's base colour
// (baseColorFactor * baseColorTexture * COLOR_0) and may clamp it at 0 (ringing).
//
// Default: "texcoord" packing. Insert `#define SH_PACKING_CUSTOM` after the #version line for
// "custom" packing, or `#define SH_CHANNELS_RGB` for "custom" packing of an RGB transfer
// ("channels": 3, spec README eq. 13: radiance_c = sum_i L_i,c * g_{3i+c}, 7 vec4 attributes). Attribute names are placeholders: bind aSH0..aSH4 to the accessors named by the
// primitive's extension `attributes` array, in that order (e.g. TEXCOORD_1..TEXCOORD_5).
//
// Quantized storage (the primitive's extension has "quantization", spec README eq. 15): insert
// `#define SH_QUANTIZED` as well. The attributes are then normalized UNSIGNED_SHORT/UNSIGNED_BYTE
// (the GL unpacks them to q in [0, 1]), and each is dequantized before the sum,
// g = offset + scale * q, with the uniforms uSHScale[k] / uSHOffset[k] holding values
// c*k .. c*k + c-1 of quantization.scale / quantization.offset for attribute k (c = 2 for
// "texcoord", 4 for "custom"; 0 past the last value).
//
// Only constant array indices are used (GLSL ES 3.00 section 4.1.9 / Appendix A rules hold trivially).
//
// Extending to n bands: declare uSHEnv[n*n] and ceil((n*n + lights)/2) vec2 (or ceil(.../4) vec4)
// attributes, and add one term per coefficient following the same rule, e.g. for 4 bands with
// "texcoord" and one light (value 16):
//     ... + env[9] * t4.y + env[10] * t5.x + env[11] * t5.y + ... + env[15] * t7.y + lights[0] * t8.x
// (attributes cannot be indexed, so the sum is written out; a generator loop over i emits
// "env[i] * t{i/2}.{x,y}[i%2]"). With "custom" packing 4 bands fill exactly four vec4 attributes.

precision highp float;

uniform mat4 uModelViewProjection;
// L_i, i = 0..8, linear RGB radiance coefficients in index order.
uniform vec3 uSHEnv[9];
// E_j, the irradiance of baked light j (eq. 25), linear RGB; 0 where it must not shine.
uniform vec3 uSHLights[3];
#ifdef SH_QUANTIZED
#if defined(SH_PACKING_CUSTOM) || defined(SH_CHANNELS_RGB)
// Component j of element k: quantization.scale / .offset [4k + j] (eq. 15).
uniform vec4 uSHScale4[7];
uniform vec4 uSHOffset4[7];
#else
// Component j of element k: quantization.scale / .offset [2k + j] (eq. 15).
uniform vec2 uSHScale2[5];
uniform vec2 uSHOffset2[5];
#endif
#endif

layout(location = 0) in vec3 aPosition;
#ifdef SH_CHANNELS_RGB
// "custom" packing with "channels": 3: value k = 3i + c (coefficient i, channel c).
layout(location = 1) in vec4 aSHc0; // attributes[0] (_SH_TRANSFER_0): g0r g0g g0b g1r
layout(location = 2) in vec4 aSHc1; // attributes[1]: g1g g1b g2r g2g
layout(location = 3) in vec4 aSHc2; // attributes[2]: g2b g3r g3g g3b
layout(location = 4) in vec4 aSHc3; // attributes[3]: g4r g4g g4b g5r
layout(location = 5) in vec4 aSHc4; // attributes[4]: g5g g5b g6r g6g
layout(location = 6) in vec4 aSHc5; // attributes[5]: g6b g7r g7g g7b
layout(location = 7) in vec4 aSHc6; // attributes[6] (_SH_TRANSFER_6): g8r g8g g8b t0
#else
#ifdef SH_PACKING_CUSTOM
layout(location = 1) in vec4 aSHc0; // attributes[0] (_SH_TRANSFER_0): g0 g1 g2 g3
layout(location = 2) in vec4 aSHc1; // attributes[1] (_SH_TRANSFER_1): g4 g5 g6 g7
layout(location = 3) in vec4 aSHc2; // attributes[2] (_SH_TRANSFER_2): g8 t0 t1 t2
#else
layout(location = 1) in vec2 aSH0; // attributes[0]: g0 g1
layout(location = 2) in vec2 aSH1; // attributes[1]: g2 g3
layout(location = 3) in vec2 aSH2; // attributes[2]: g4 g5
layout(location = 4) in vec2 aSH3; // attributes[3]: g6 g7
layout(location = 5) in vec2 aSH4; // attributes[4]: g8 t0
#endif
#endif

out vec3 vRadiance;

// Spec README eq. 15: g = offset + scale * q, q the normalized attribute value.
vec2 shDequantize2(const vec2 q, const vec2 scale, const vec2 offset) {
    return offset + scale * q;
}

vec4 shDequantize4(const vec4 q, const vec4 scale, const vec4 offset) {
    return offset + scale * q;
}

// sum_i L_i g_i + E_0 t_0 for "texcoord" packing, 3 bands: g_i = t[i/2][i%2], t_0 value 9 = t4.y
// (eq. 25; lights[1], lights[2] are not stored in these attributes).
vec3 shRadianceTexcoord3(const vec3 env[9], const vec3 lights[3], const vec2 t0, const vec2 t1,
                         const vec2 t2, const vec2 t3, const vec2 t4) {
    return env[0] * t0.x + env[1] * t0.y
         + env[2] * t1.x + env[3] * t1.y
         + env[4] * t2.x + env[5] * t2.y
         + env[6] * t3.x + env[7] * t3.y
         + env[8] * t4.x
         + lights[0] * t4.y;
}

// sum_i L_i g_i + sum_j E_j t_j for "custom" packing, 3 bands: g_i = s[i/4][i%4], t_j value 9 + j.
vec3 shRadianceCustom3(const vec3 env[9], const vec3 lights[3], const vec4 s0, const vec4 s1,
                       const vec4 s2) {
    return env[0] * s0.x + env[1] * s0.y + env[2] * s0.z + env[3] * s0.w
         + env[4] * s1.x + env[5] * s1.y + env[6] * s1.z + env[7] * s1.w
         + env[8] * s2.x
         + lights[0] * s2.y + lights[1] * s2.z + lights[2] * s2.w;
}

// sum_i L_i (*) g_i + E_0 t_0 for "custom" packing, 3 bands, "channels": 3 (spec README, eq. 13):
// each vertex stores 27 values, value k = 3i + c is coefficient i of channel c, at s[k/4][k%4]
// (eq. 10 with k in place of i); L_i is multiplied component-wise with (g_3i, g_3i+1, g_3i+2).
// t_0 is value 27 = s6.w (eq. 25).
vec3 shRadianceCustom3RGB(const vec3 env[9], const vec3 lights[3], const vec4 s0, const vec4 s1,
                          const vec4 s2, const vec4 s3, const vec4 s4, const vec4 s5,
                          const vec4 s6) {
    return env[0] * vec3(s0.x, s0.y, s0.z)
         + env[1] * vec3(s0.w, s1.x, s1.y)
         + env[2] * vec3(s1.z, s1.w, s2.x)
         + env[3] * vec3(s2.y, s2.z, s2.w)
         + env[4] * vec3(s3.x, s3.y, s3.z)
         + env[5] * vec3(s3.w, s4.x, s4.y)
         + env[6] * vec3(s4.z, s4.w, s5.x)
         + env[7] * vec3(s5.y, s5.z, s5.w)
         + env[8] * vec3(s6.x, s6.y, s6.z)
         + lights[0] * s6.w;
}

void main() {
#ifdef SH_QUANTIZED
#ifdef SH_CHANNELS_RGB
    vRadiance = shRadianceCustom3RGB(uSHEnv, uSHLights,
        shDequantize4(aSHc0, uSHScale4[0], uSHOffset4[0]),
        shDequantize4(aSHc1, uSHScale4[1], uSHOffset4[1]),
        shDequantize4(aSHc2, uSHScale4[2], uSHOffset4[2]),
        shDequantize4(aSHc3, uSHScale4[3], uSHOffset4[3]),
        shDequantize4(aSHc4, uSHScale4[4], uSHOffset4[4]),
        shDequantize4(aSHc5, uSHScale4[5], uSHOffset4[5]),
        shDequantize4(aSHc6, uSHScale4[6], uSHOffset4[6]));
#else
#ifdef SH_PACKING_CUSTOM
    vRadiance = shRadianceCustom3(uSHEnv, uSHLights,
        shDequantize4(aSHc0, uSHScale4[0], uSHOffset4[0]),
        shDequantize4(aSHc1, uSHScale4[1], uSHOffset4[1]),
        shDequantize4(aSHc2, uSHScale4[2], uSHOffset4[2]));
#else
    vRadiance = shRadianceTexcoord3(uSHEnv, uSHLights,
        shDequantize2(aSH0, uSHScale2[0], uSHOffset2[0]),
        shDequantize2(aSH1, uSHScale2[1], uSHOffset2[1]),
        shDequantize2(aSH2, uSHScale2[2], uSHOffset2[2]),
        shDequantize2(aSH3, uSHScale2[3], uSHOffset2[3]),
        shDequantize2(aSH4, uSHScale2[4], uSHOffset2[4]));
#endif
#endif
#else
#ifdef SH_CHANNELS_RGB
    vRadiance = shRadianceCustom3RGB(uSHEnv, uSHLights, aSHc0, aSHc1, aSHc2, aSHc3, aSHc4, aSHc5, aSHc6);
#else
#ifdef SH_PACKING_CUSTOM
    vRadiance = shRadianceCustom3(uSHEnv, uSHLights, aSHc0, aSHc1, aSHc2);
#else
    vRadiance = shRadianceTexcoord3(uSHEnv, uSHLights, aSH0, aSH1, aSH2, aSH3, aSH4);
#endif
#endif
#endif
    gl_Position = uModelViewProjection * vec4(aPosition, 1.0);
}
