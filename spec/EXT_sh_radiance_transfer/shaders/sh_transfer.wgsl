// EXT_sh_radiance_transfer: reference vertex shader, WGSL, 3 bands (9 coefficients).
// Same math as sh_transfer.glsl (spec README, eq. 9, 10 and 25):
//     radiance = sum_i L_i * g_i + sum_j E_j * t_j,   index i = l(l+1)+m
//     "texcoord" packing: g_i = component (i mod 2) of attributes[i / 2]   (VEC2 float TEXCOORD_k)
//     "custom"   packing: g_i = component (i mod 4) of attributes[i / 4]   (VEC4 float _SH_TRANSFER_k)
//     t_j: baked light j (the primitive's `lights[j]`), value channels*n*n + j of the same rule;
//     E_j = u.lights[j], its irradiance while its environment is shown unrotated, else 0 (see
//     sh_transfer.glsl). 3 bands: one light value in "texcoord" (t4.y) and RGB (s6.w), three in
//     "custom" (s2.yzw).
// Three entry points: vs_texcoord, vs_custom and vs_custom_rgb ("custom" packing of an RGB
// transfer, "channels": 3, eq. 13: radiance_c = sum_i L_i,c * g_{3i+c}, value k = 3i + c at
// component k mod 4 of attributes[k / 4]). Bind the vertex buffers of the accessors named by the
// primitive's extension `attributes` array, in that order, to the @location slots below. The
// fragment stage multiplies the interpolated radiance by the material's base colour
// (baseColorFactor * baseColorTexture * COLOR_0) and may clamp it at 0 (ringing).
//
// Quantized storage ("quantization" present, spec README eq. 15): the vs_*_quantized entry points
// dequantize each attribute, g = offset + scale * q (q the normalized UNSIGNED_SHORT/BYTE value in
// [0, 1]), with q.scale[k] / q.offset[k] holding values c*k .. c*k + c-1 of quantization.scale /
// quantization.offset for attribute k (c = 2 for "texcoord" in .xy, 4 for "custom"; 0 past the end).
//
// Extending to n bands: use array<vec3<f32>, n*n> and ceil(n*n/2) vec2 (or ceil(n*n/4) vec4)
// inputs, one term per coefficient following the same rule.

struct ShUniforms {
    model_view_projection: mat4x4<f32>,
    // L_i, i = 0..8, linear RGB radiance coefficients in index order (std140-like stride 16).
    env: array<vec3<f32>, 9>,
    // E_j, the irradiance of baked light j (eq. 25), linear RGB; 0 where it must not shine.
    lights: array<vec3<f32>, 3>,
}

@group(0) @binding(0) var<uniform> u: ShUniforms;

// Per-attribute quantization.scale / .offset, for the vs_*_quantized entry points (eq. 15).
struct ShQuantization {
    scale: array<vec4<f32>, 7>,
    offset: array<vec4<f32>, 7>,
}

@group(0) @binding(1) var<uniform> q: ShQuantization;

// Spec README eq. 15: g = offset + scale * q, q the normalized attribute value.
fn sh_dequantize2(value: vec2<f32>, scale: vec2<f32>, offset: vec2<f32>) -> vec2<f32> {
    return offset + scale * value;
}

fn sh_dequantize4(value: vec4<f32>, scale: vec4<f32>, offset: vec4<f32>) -> vec4<f32> {
    return offset + scale * value;
}

struct VertexOutput {
    @builtin(position) position: vec4<f32>,
    @location(0) radiance: vec3<f32>,
}

// sum_i L_i g_i + E_0 t_0 for "texcoord" packing, 3 bands: g_i = t[i/2][i%2], t_0 = t4.y (eq. 25).
fn sh_radiance_texcoord3(env: array<vec3<f32>, 9>, lights: array<vec3<f32>, 3>, t0: vec2<f32>,
                         t1: vec2<f32>, t2: vec2<f32>, t3: vec2<f32>, t4: vec2<f32>) -> vec3<f32> {
    return env[0] * t0.x + env[1] * t0.y
         + env[2] * t1.x + env[3] * t1.y
         + env[4] * t2.x + env[5] * t2.y
         + env[6] * t3.x + env[7] * t3.y
         + env[8] * t4.x
         + lights[0] * t4.y;
}

// sum_i L_i g_i + sum_j E_j t_j for "custom" packing, 3 bands: g_i = s[i/4][i%4], t_j value 9 + j.
fn sh_radiance_custom3(env: array<vec3<f32>, 9>, lights: array<vec3<f32>, 3>, s0: vec4<f32>,
                       s1: vec4<f32>, s2: vec4<f32>) -> vec3<f32> {
    return env[0] * s0.x + env[1] * s0.y + env[2] * s0.z + env[3] * s0.w
         + env[4] * s1.x + env[5] * s1.y + env[6] * s1.z + env[7] * s1.w
         + env[8] * s2.x
         + lights[0] * s2.y + lights[1] * s2.z + lights[2] * s2.w;
}

// sum_i L_i (*) g_i + E_0 t_0 for "custom" packing, 3 bands, "channels": 3 (spec README, eq. 13):
// value k = 3i + c is coefficient i of channel c, at s[k/4][k%4]; L_i times (g_3i, g_3i+1,
// g_3i+2) component-wise; t_0 is value 27 = s6.w (eq. 25).
fn sh_radiance_custom3_rgb(env: array<vec3<f32>, 9>, lights: array<vec3<f32>, 3>, s0: vec4<f32>,
                           s1: vec4<f32>, s2: vec4<f32>, s3: vec4<f32>, s4: vec4<f32>,
                           s5: vec4<f32>, s6: vec4<f32>) -> vec3<f32> {
    return env[0] * vec3<f32>(s0.x, s0.y, s0.z)
         + env[1] * vec3<f32>(s0.w, s1.x, s1.y)
         + env[2] * vec3<f32>(s1.z, s1.w, s2.x)
         + env[3] * vec3<f32>(s2.y, s2.z, s2.w)
         + env[4] * vec3<f32>(s3.x, s3.y, s3.z)
         + env[5] * vec3<f32>(s3.w, s4.x, s4.y)
         + env[6] * vec3<f32>(s4.z, s4.w, s5.x)
         + env[7] * vec3<f32>(s5.y, s5.z, s5.w)
         + env[8] * vec3<f32>(s6.x, s6.y, s6.z)
         + lights[0] * s6.w;
}

@vertex
fn vs_texcoord(
    @location(0) position: vec3<f32>,
    @location(1) sh0: vec2<f32>, // attributes[0]: g0 g1
    @location(2) sh1: vec2<f32>, // attributes[1]: g2 g3
    @location(3) sh2: vec2<f32>, // attributes[2]: g4 g5
    @location(4) sh3: vec2<f32>, // attributes[3]: g6 g7
    @location(5) sh4: vec2<f32>, // attributes[4]: g8 t0
) -> VertexOutput {
    var out: VertexOutput;
    out.position = u.model_view_projection * vec4<f32>(position, 1.0);
    out.radiance = sh_radiance_texcoord3(u.env, u.lights, sh0, sh1, sh2, sh3, sh4);
    return out;
}

@vertex
fn vs_custom(
    @location(0) position: vec3<f32>,
    @location(1) shc0: vec4<f32>, // attributes[0] (_SH_TRANSFER_0): g0 g1 g2 g3
    @location(2) shc1: vec4<f32>, // attributes[1] (_SH_TRANSFER_1): g4 g5 g6 g7
    @location(3) shc2: vec4<f32>, // attributes[2] (_SH_TRANSFER_2): g8 t0 t1 t2
) -> VertexOutput {
    var out: VertexOutput;
    out.position = u.model_view_projection * vec4<f32>(position, 1.0);
    out.radiance = sh_radiance_custom3(u.env, u.lights, shc0, shc1, shc2);
    return out;
}

@vertex
fn vs_custom_rgb(
    @location(0) position: vec3<f32>,
    @location(1) shc0: vec4<f32>, // attributes[0] (_SH_TRANSFER_0): g0r g0g g0b g1r
    @location(2) shc1: vec4<f32>, // attributes[1]: g1g g1b g2r g2g
    @location(3) shc2: vec4<f32>, // attributes[2]: g2b g3r g3g g3b
    @location(4) shc3: vec4<f32>, // attributes[3]: g4r g4g g4b g5r
    @location(5) shc4: vec4<f32>, // attributes[4]: g5g g5b g6r g6g
    @location(6) shc5: vec4<f32>, // attributes[5]: g6b g7r g7g g7b
    @location(7) shc6: vec4<f32>, // attributes[6] (_SH_TRANSFER_6): g8r g8g g8b t0
) -> VertexOutput {
    var out: VertexOutput;
    out.position = u.model_view_projection * vec4<f32>(position, 1.0);
    out.radiance = sh_radiance_custom3_rgb(u.env, u.lights, shc0, shc1, shc2, shc3, shc4, shc5, shc6);
    return out;
}

@vertex
fn vs_texcoord_quantized(
    @location(0) position: vec3<f32>,
    @location(1) sh0: vec2<f32>, // attributes[0], normalized: q0 q1
    @location(2) sh1: vec2<f32>,
    @location(3) sh2: vec2<f32>,
    @location(4) sh3: vec2<f32>,
    @location(5) sh4: vec2<f32>, // attributes[4]: q8, q of t0
) -> VertexOutput {
    var out: VertexOutput;
    out.position = u.model_view_projection * vec4<f32>(position, 1.0);
    out.radiance = sh_radiance_texcoord3(u.env, u.lights,
        sh_dequantize2(sh0, q.scale[0].xy, q.offset[0].xy),
        sh_dequantize2(sh1, q.scale[1].xy, q.offset[1].xy),
        sh_dequantize2(sh2, q.scale[2].xy, q.offset[2].xy),
        sh_dequantize2(sh3, q.scale[3].xy, q.offset[3].xy),
        sh_dequantize2(sh4, q.scale[4].xy, q.offset[4].xy));
    return out;
}

@vertex
fn vs_custom_quantized(
    @location(0) position: vec3<f32>,
    @location(1) shc0: vec4<f32>, // attributes[0], normalized: q0 q1 q2 q3
    @location(2) shc1: vec4<f32>,
    @location(3) shc2: vec4<f32>, // attributes[2]: q8, q of t0 t1 t2
) -> VertexOutput {
    var out: VertexOutput;
    out.position = u.model_view_projection * vec4<f32>(position, 1.0);
    out.radiance = sh_radiance_custom3(u.env, u.lights,
        sh_dequantize4(shc0, q.scale[0], q.offset[0]),
        sh_dequantize4(shc1, q.scale[1], q.offset[1]),
        sh_dequantize4(shc2, q.scale[2], q.offset[2]));
    return out;
}

@vertex
fn vs_custom_rgb_quantized(
    @location(0) position: vec3<f32>,
    @location(1) shc0: vec4<f32>, // attributes[0], normalized: values 0..3
    @location(2) shc1: vec4<f32>,
    @location(3) shc2: vec4<f32>,
    @location(4) shc3: vec4<f32>,
    @location(5) shc4: vec4<f32>,
    @location(6) shc5: vec4<f32>,
    @location(7) shc6: vec4<f32>, // attributes[6]: values 24..27
) -> VertexOutput {
    var out: VertexOutput;
    out.position = u.model_view_projection * vec4<f32>(position, 1.0);
    out.radiance = sh_radiance_custom3_rgb(u.env, u.lights,
        sh_dequantize4(shc0, q.scale[0], q.offset[0]),
        sh_dequantize4(shc1, q.scale[1], q.offset[1]),
        sh_dequantize4(shc2, q.scale[2], q.offset[2]),
        sh_dequantize4(shc3, q.scale[3], q.offset[3]),
        sh_dequantize4(shc4, q.scale[4], q.offset[4]),
        sh_dequantize4(shc5, q.scale[5], q.offset[5]),
        sh_dequantize4(shc6, q.scale[6], q.offset[6]));
    return out;
}
