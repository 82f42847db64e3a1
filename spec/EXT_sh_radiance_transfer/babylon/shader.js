// EXT_sh_radiance_transfer for Babylon.js: the shader text of the material plugin and the vertex
// attribute budget, as pure functions (no Babylon.js import, so Node can test them directly).
// Equation numbers refer to ../README.md.

import { radianceExpression } from '../three/sh.js';

/** The vertex-buffer kind of coefficient attribute k (Babylon kinds are free-form strings). */
export const attributeKind = (k) => `shTransfer${k}`;

/**
 * Coefficient attributes eqs. (10) and (13) need for the first `bands` bands of a plan:
 * ⌈channels·bands²/components⌉, or all of the plan's (the baked lights' values too) for all its
 * bands.
 */
export function attributesForBands(plan, bands) {
  if (bands >= plan.bands) return plan.attributes?.length ?? Math.ceil((plan.channels * bands * bands + (plan.lights?.length ?? 0)) / plan.components);
  return Math.ceil((plan.channels * bands * bands) / plan.components);
}

/**
 * Vertex attributes Babylon's PBR shader binds for a primitive besides the coefficients: POSITION,
 * NORMAL, TANGENT (with a normal texture), one UV set per distinct `texCoord` a texture of the
 * material uses, COLOR_0, JOINTS/WEIGHTS pairs, and the four world-matrix rows of a mesh that
 * several nodes instance.
 * @param {object} primitive the glTF primitive  @param {object|undefined} material its glTF material
 * @param {boolean} instanced the mesh is drawn by more than one node
 */
export function otherAttributes(primitive, material, instanced) {
  const a = primitive?.attributes ?? {};
  let n = 0;
  for (const name of ['POSITION', 'NORMAL', 'COLOR_0', 'JOINTS_0', 'WEIGHTS_0', 'JOINTS_1', 'WEIGHTS_1']) if (a[name] !== undefined) n++;
  if (a.TANGENT !== undefined && material?.normalTexture) n++;
  // Every textureInfo of the material and its extensions: members named "…Texture" with an index.
  const sets = new Set();
  // Members starting with "_" are a loader's run-time data (Babylon's refer back to the scene).
  const visit = (o, depth) => {
    for (const [key, v] of Object.entries(o ?? {})) {
      if (!v || typeof v !== 'object' || key.startsWith('_')) continue;
      if (key.endsWith('Texture') && Number.isInteger(v.index)) sets.add(v.texCoord ?? 0);
      else if (depth < 4) visit(v, depth + 1);
    }
  };
  visit(material, 0);
  n += sets.size;
  if (instanced) n += 4;
  return n;
}

/**
 * The most bands of the plan whose coefficient attributes fit in `available` vertex attributes
 * (0 when not even one band fits). The first n'² coefficients of a transfer are a valid n'-band
 * transfer (README "Attribute limits"), and they are the first attributes in eq. (10) order.
 */
export function bandsThatFit(plan, available) {
  for (let b = plan.bands; b >= 1; b--) if (attributesForBands(plan, b) <= available) return b;
  return 0;
}

/**
 * The packing that would fit `available` coefficient attributes for the full plan, or null:
 * "custom" (VEC4) needs half the attributes of "texcoord" (VEC2).
 */
export function packingThatFits(plan, available) {
  const custom = Math.ceil((plan.channels * plan.bands * plan.bands + (plan.lights?.length ?? 0)) / 4);
  return custom <= available ? { packing: 'custom', attributes: custom } : null;
}

/**
 * The code the material plugin injects into Babylon's PBR shaders, by injection point, for one
 * stage (`"vertex"` or `"fragment"`) and language (`"GLSL"` or `"WGSL"`). `shader` describes what
 * the plugin binds: `{ bands, components, channels, attributes, quantized, clampNegative, lights,
 * directLights }`, where `bands` may be a prefix of the plan's bands, `attributes` the count
 * actually bound, `lights` the baked-light slots read from them (`{ attribute, component }`, the
 * plan's), and `directLights` whether Babylon's punctual lights are added.
 *
 * Vertex stage: S = Σ L_i g_i (eq. 9, or eq. 13 per channel for RGB transfers) from the bound
 * attributes, with g = offset + scale·q per attribute for quantized storage (eq. 15; Babylon hands
 * normalized UNSIGNED_SHORT/BYTE attributes to the GPU as normalized, so q ∈ [0, 1]); S goes to
 * the fragment stage as the varying vSHRadiance (Gouraud), with E_j·t_j of each baked light
 * added (eq. 25; E_j the uniform shLights[j]). Fragment stage: the base colour (PBR
 * `surfaceAlbedo` before the reflectivity block scales it: baseColorFactor × baseColorTexture ×
 * COLOR_0, linear) is kept, and after Babylon's lighting the final colour is replaced by
 * baseColor × max(S, 0) + emissive, before fog and image processing (tone mapping, sRGB).
 */
export function shaderCode(shader, stage, language) {
  const { bands, components, channels, attributes, quantized, clampNegative = true, lights = [], directLights = false } = shader;
  const wgsl = language === 'WGSL';
  const vecType = wgsl ? (components === 2 ? 'vec2f' : 'vec4f') : components === 2 ? 'vec2' : 'vec4';
  const sw = components === 2 ? '.xy' : '';
  const ks = Array.from({ length: attributes }, (_, k) => k);
  if (stage === 'vertex') {
    const defs = ks.map((k) => (wgsl ? `attribute ${attributeKind(k)}: ${vecType};` : `attribute ${vecType} ${attributeKind(k)};`));
    defs.push(wgsl ? 'varying vSHRadiance: vec3f;' : 'varying vec3 vSHRadiance;');
    const body = [];
    for (const k of ks) {
      const q = wgsl ? `vertexInputs.${attributeKind(k)}` : attributeKind(k);
      const u = (name) => (wgsl ? `uniforms.${name}[${k}]${sw}` : `${name}[${k}]${sw}`);
      const g = quantized ? `${u('shOffset')} + ${u('shScale')} * ${q}` : q;
      body.push(wgsl ? `let shG${k}: ${vecType} = ${g};` : `${vecType} shG${k} = ${g};`);
    }
    let expr = radianceExpression(bands, components, channels, 'shG', lights);
    if (wgsl) expr = expr.replaceAll('shEnv[', 'uniforms.shEnv[').replaceAll('shLights[', 'uniforms.shLights[');
    body.push(wgsl ? `vertexOutputs.vSHRadiance = ${expr};` : `vSHRadiance = ${expr};`);
    return {
      CUSTOM_VERTEX_DEFINITIONS: defs.join('\n'),
      CUSTOM_VERTEX_MAIN_END: `{\n${body.join('\n')}\n}`,
    };
  }
  const radiance = wgsl ? 'fragmentInputs.vSHRadiance' : 'vSHRadiance';
  let clamped = clampNegative ? (wgsl ? `max(${radiance}, vec3f(0.0))` : `max(${radiance}, vec3(0.0))`) : radiance;
  // "light" lights (eq. 25): Babylon's direct light loop has summed each punctual light's
  // diffuse term, Lambert 1/π × NdotL × colour × intensity × shadow (the extension sets the
  // Lambert diffuse model), into diffuseBase; the base colour multiplies it here.
  if (directLights) clamped = `(${clamped} + diffuseBase)`;
  return wgsl
    ? {
        CUSTOM_FRAGMENT_DEFINITIONS: 'varying vSHRadiance: vec3f;',
        CUSTOM_FRAGMENT_BEFORE_LIGHTS: 'var shBaseColor: vec3f = surfaceAlbedo;',
        CUSTOM_FRAGMENT_BEFORE_FOG: `finalColor = vec4f(shBaseColor * ${clamped} + finalEmissive, finalColor.a);`,
      }
    : {
        CUSTOM_FRAGMENT_DEFINITIONS: 'varying vec3 vSHRadiance;',
        CUSTOM_FRAGMENT_BEFORE_LIGHTS: 'vec3 shBaseColor = surfaceAlbedo;',
        CUSTOM_FRAGMENT_BEFORE_FOG: `finalColor.rgb = shBaseColor * ${clamped} + finalEmissive;`,
      };
}
