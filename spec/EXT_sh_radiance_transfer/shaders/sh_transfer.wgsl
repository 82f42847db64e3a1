// EXT_sh_radiance_transfer: reference vertex shader, WGSL, 3 bands (9 coefficients).
// Same math as sh_transfer.glsl (spec README, eq. 9 and 10):
//     radiance = sum_i L_i * g_i,   index i = l(l+1)+m
//     "texcoord" packing: g_i = component (i mod 2) of attributes[i / 2]   (VEC2 float TEXCOORD_k)
//     "custom"   packing: g_i = component (i mod 4) of attributes[i / 4]   (VEC4 float _SH_TRANSFER_k)
// Two entry points: vs_texcoord and vs_custom. Bind the vertex buffers of the accessors named by the
// primitive's extension `attributes` array, in that order, to the @location slots below. The
// fragment stage multiplies the interpolated radiance by the material's base colour
// (baseColorFactor * baseColorTexture * COLOR_0) and may clamp it at 0 (ringing).
//
// Extending to n bands: use array<vec3<f32>, n*n> and ceil(n*n/2) vec2 (or ceil(n*n/4) vec4)
// inputs, one term per coefficient following the same rule.

struct ShUniforms {
    model_view_projection: mat4x4<f32>,
    // L_i, i = 0..8, linear RGB radiance coefficients in index order (std140-like stride 16).
    env: array<vec3<f32>, 9>,
}

@group(0) @binding(0) var<uniform> u: ShUniforms;

struct VertexOutput {
    @builtin(position) position: vec4<f32>,
    @location(0) radiance: vec3<f32>,
}

// sum_i L_i g_i for "texcoord" packing, 3 bands: g_i = t[i/2][i%2].
fn sh_radiance_texcoord3(env: array<vec3<f32>, 9>, t0: vec2<f32>, t1: vec2<f32>, t2: vec2<f32>,
                         t3: vec2<f32>, t4: vec2<f32>) -> vec3<f32> {
    return env[0] * t0.x + env[1] * t0.y
         + env[2] * t1.x + env[3] * t1.y
         + env[4] * t2.x + env[5] * t2.y
         + env[6] * t3.x + env[7] * t3.y
         + env[8] * t4.x;
}

// sum_i L_i g_i for "custom" packing, 3 bands: g_i = s[i/4][i%4].
fn sh_radiance_custom3(env: array<vec3<f32>, 9>, s0: vec4<f32>, s1: vec4<f32>,
                       s2: vec4<f32>) -> vec3<f32> {
    return env[0] * s0.x + env[1] * s0.y + env[2] * s0.z + env[3] * s0.w
         + env[4] * s1.x + env[5] * s1.y + env[6] * s1.z + env[7] * s1.w
         + env[8] * s2.x;
}

@vertex
fn vs_texcoord(
    @location(0) position: vec3<f32>,
    @location(1) sh0: vec2<f32>, // attributes[0]: g0 g1
    @location(2) sh1: vec2<f32>, // attributes[1]: g2 g3
    @location(3) sh2: vec2<f32>, // attributes[2]: g4 g5
    @location(4) sh3: vec2<f32>, // attributes[3]: g6 g7
    @location(5) sh4: vec2<f32>, // attributes[4]: g8 0
) -> VertexOutput {
    var out: VertexOutput;
    out.position = u.model_view_projection * vec4<f32>(position, 1.0);
    out.radiance = sh_radiance_texcoord3(u.env, sh0, sh1, sh2, sh3, sh4);
    return out;
}

@vertex
fn vs_custom(
    @location(0) position: vec3<f32>,
    @location(1) shc0: vec4<f32>, // attributes[0] (_SH_TRANSFER_0): g0 g1 g2 g3
    @location(2) shc1: vec4<f32>, // attributes[1] (_SH_TRANSFER_1): g4 g5 g6 g7
    @location(3) shc2: vec4<f32>, // attributes[2] (_SH_TRANSFER_2): g8 0 0 0
) -> VertexOutput {
    var out: VertexOutput;
    out.position = u.model_view_projection * vec4<f32>(position, 1.0);
    out.radiance = sh_radiance_custom3(u.env, shc0, shc1, shc2);
    return out;
}
