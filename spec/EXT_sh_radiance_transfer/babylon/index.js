// EXT_sh_radiance_transfer for Babylon.js: a glTF loader extension that lights baked primitives
// with their precomputed radiance transfer (../README.md, eq. 9):
//
//     L_out = baseColor · max(Σ_i L_i g_i, 0)  (+ emissive)
//
// or, for an RGB transfer ("channels": 3; eq. 13), per channel c: baseColor_c · max(Σ_i L_i,c g_{3i+c}, 0).
//
// Babylon's glTF loader maps only TEXCOORD_0…5 to uv…uv6 and drops custom attributes, so the
// extension loads every accessor the primitive's extension lists itself (the loader's
// `_loadVertexAccessorAsync`, which keeps normalized UNSIGNED_SHORT/BYTE storage normalized) and
// sets them on the mesh as vertex buffers of the kinds shTransfer0…k. Each baked primitive gets a
// clone of its PBRMaterial with a material plugin (GLSL and WGSL) that computes Σ L_i g_i per
// vertex and replaces Babylon's lighting by baseColor × that sum per fragment, before fog and
// image processing.
//
// Environment lights (README "Lights", eq. 25): a "baked" light adds E·t in the vertex stage while
// its environment is shown unrotated. A "light" light is the DirectionalLight Babylon's
// KHR_lights_punctual loader makes (colour and intensity as stored; a directional light's
// intensity is illuminance, photometric scale 1, so colour × intensity = E); the SH material keeps
// Babylon's direct diffuse sum with the Lambert model, so it adds baseColor · E · max(n·d, 0)/π
// with Babylon's shadows, and the control turns the light's node with setRotation.
//
//     import '@babylonjs/loaders/glTF/2.0/index.js';
//     import { registerSHRadianceTransfer, getSHRadianceTransfer } from './index.js';
//     registerSHRadianceTransfer();
//     const result = await ImportMeshAsync('scene.glb', scene);
//     getSHRadianceTransfer(result).setRotationY(45); // .setEnvironment(…), .setEnabled(false)

import { MaterialPluginBase } from '@babylonjs/core/Materials/materialPluginBase.js';
import { Quaternion, Vector3 } from '@babylonjs/core/Maths/math.vector.js';
import { registerGLTFExtension, unregisterGLTFExtension } from '@babylonjs/loaders/glTF/2.0/glTFLoaderExtensionRegistry.js';
import {
  EXTENSION_NAME,
  SHControl,
  dequantizationUniforms,
  matrixToQuaternion,
  planPrimitive,
  quaternionToMatrix,
} from '../three/sh.js';
import { attributeKind, attributesForBands, bandsThatFit, otherAttributes, packingThatFits, shaderCode } from './shader.js';

export { EXTENSION_NAME } from '../three/sh.js';
export { framing } from '../three/framing.js';
export * from './shader.js';

/** The name of the material plugin (one per SH-lit material). */
export const PLUGIN_NAME = 'SHRadianceTransfer';

/** Babylon's ShaderLanguage enum values (Materials/shaderLanguage.js). */
const WGSL = 1;
/** PBRBRDFConfiguration.baseDiffuseModel: Lambert, 1/π (Shaders/ShadersInclude/pbrBRDFFunctions). */
const BRDF_DIFFUSE_MODEL_LAMBERT = 2;

/**
 * Converts a [x, y, z, w] quaternion, a Babylon Quaternion (its x, y, z, w) or a row-major 3×3
 * array, all in glTF axes, to a row-major 3×3 array.
 */
function toRowMajor3(r) {
  if (r == null) return [1, 0, 0, 0, 1, 0, 0, 0, 1];
  if (Array.isArray(r) && r.length === 9) return r.slice();
  if (Array.isArray(r) && r.length === 4) return quaternionToMatrix(r);
  if (typeof r === 'object' && ['x', 'y', 'z', 'w'].every((k) => Number.isFinite(r[k]))) return quaternionToMatrix([r.x, r.y, r.z, r.w]);
  throw new Error('rotation must be a Quaternion, [x,y,z,w] or a row-major 3×3 array (glTF axes)');
}

/**
 * The material plugin of one SH-lit material: its shader code comes from `shaderCode` (shader.js),
 * its uniforms are the n² RGB coefficients `shEnv` and, for quantized storage, per-attribute
 * `shScale` and `shOffset` (eq. 15).
 */
export class SHRadianceTransferMaterialPlugin extends MaterialPluginBase {
  /**
   * @param {import('@babylonjs/core').Material} material a PBRMaterial
   * @param {object} shader `{ bands, components, channels, attributes, quantized, clampNegative, lights, directLights }`
   * @param {{scale: number[][], offset: number[][]}|null} dequantization per-attribute uniforms
   */
  constructor(material, shader, dequantization) {
    // The defines name the shader variant: Babylon caches compiled effects by their defines.
    super(material, PLUGIN_NAME, 200, {
      SH_RADIANCE_TRANSFER: false,
      SH_BANDS: shader.bands,
      SH_COMPONENTS: shader.components,
      SH_CHANNELS: shader.channels,
      SH_ATTRIBUTES: shader.attributes,
      SH_QUANTIZED: !!shader.quantized,
      SH_CLAMP: shader.clampNegative !== false,
      SH_LIGHTS: (shader.lights ?? []).map((l) => `${l.attribute}.${l.component}`).join('_') || 0,
      SH_DIRECT_LIGHTS: !!shader.directLights,
    }, false);
    this.shader = shader;
    this.doNotSerialize = true;
    /** RGB coefficients, 3 floats per coefficient (uploaded as vec3 array). */
    this.coefficients = new Float32Array(3 * shader.bands * shader.bands);
    /** Irradiance of each baked-light slot, 3 floats per slot (0 while the light must not shine). */
    this.lightIrradiance = new Float32Array(3 * (shader.lights ?? []).length);
    const flat = (rows) => Float32Array.from(rows.flatMap((v) => [v[0] ?? 0, v[1] ?? 0, v[2] ?? 0, v[3] ?? 0]));
    this._scale = dequantization ? flat(dequantization.scale.slice(0, shader.attributes)) : null;
    this._offset = dequantization ? flat(dequantization.offset.slice(0, shader.attributes)) : null;
    // Added to the material only now: adding asks for getCustomCode, which needs the fields above.
    this._pluginManager._addPlugin(this);
    this._enable(true);
  }

  getClassName() {
    return 'SHRadianceTransferMaterialPlugin';
  }

  isCompatible(shaderLanguage) {
    return shaderLanguage === 0 || shaderLanguage === WGSL;
  }

  /** Sets the n² RGB coefficients shown (array of [r, g, b]; missing ones are 0). */
  setCoefficients(coeffs) {
    const n2 = this.shader.bands * this.shader.bands;
    for (let i = 0; i < n2; i++) for (let c = 0; c < 3; c++) this.coefficients[3 * i + c] = coeffs[i]?.[c] ?? 0;
  }

  /** Sets the irradiance E_j of each baked-light slot (array of [r, g, b]). */
  setLights(lights) {
    lights.forEach((e, j) => this.lightIrradiance.set([e[0], e[1], e[2]], 3 * j));
  }

  prepareDefines(defines) {
    defines.SH_RADIANCE_TRANSFER = true;
  }

  getAttributes(attributes) {
    for (let k = 0; k < this.shader.attributes; k++) attributes.push(attributeKind(k));
  }

  getUniforms() {
    const n2 = this.shader.bands * this.shader.bands;
    const K = this.shader.attributes;
    const ubo = [{ name: 'shEnv', size: 3, type: 'vec3', arraySize: n2 }];
    let decl = `uniform vec3 shEnv[${n2}];\n`;
    const L = this.lightIrradiance.length / 3;
    if (L) {
      ubo.push({ name: 'shLights', size: 3, type: 'vec3', arraySize: L });
      decl += `uniform vec3 shLights[${L}];\n`;
    }
    if (this._scale) {
      ubo.push({ name: 'shScale', size: 4, type: 'vec4', arraySize: K }, { name: 'shOffset', size: 4, type: 'vec4', arraySize: K });
      decl += `uniform vec4 shScale[${K}];\nuniform vec4 shOffset[${K}];\n`;
    }
    // `vertex` is the declaration for engines without uniform buffers (WebGL 1).
    return { ubo, vertex: decl };
  }

  bindForSubMesh(uniformBuffer) {
    uniformBuffer.updateFloatArray('shEnv', this.coefficients);
    if (this.lightIrradiance.length) uniformBuffer.updateFloatArray('shLights', this.lightIrradiance);
    if (this._scale) {
      uniformBuffer.updateFloatArray('shScale', this._scale);
      uniformBuffer.updateFloatArray('shOffset', this._offset);
    }
  }

  getCustomCode(shaderType, shaderLanguage = 0) {
    if (shaderType !== 'vertex' && shaderType !== 'fragment') return null;
    return shaderCode(this.shader, shaderType, shaderLanguage === WGSL ? 'WGSL' : 'GLSL');
  }
}

/**
 * Run-time control of the SH lighting of one loaded asset (the same API as the three.js plugin's
 * `gltf.userData.shRadianceTransfer`, {@link SHControl}); find it with {@link getSHRadianceTransfer}.
 * `entries`: SH-lit meshes, `{ mesh, primitive, plan, bands, material, original, plugin }` (`bands`
 * as shaded); `reduced`: primitives lit with fewer bands than baked, `{ mesh, primitive, warning }`.
 * Rotations may also be a Babylon Quaternion.
 */
export class SHRadianceTransfer extends SHControl {
  constructor(root, options) {
    super(root, options);
    this.reduced = [];
    this._scene = null;
  }

  toRowMajor3(rotation) {
    return toRowMajor3(rotation);
  }

  /** Switches between the SH materials (true) and the asset's original materials (false). */
  setEnabled(enabled) {
    this._enabled = !!enabled;
    // An instance draws with its source mesh's material.
    for (const e of this.entries) if (!e.mesh.sourceMesh) e.mesh.material = this._enabled ? e.material : e.original;
  }

  /**
   * Uploads the coefficients and baked-light irradiances of every SH material, and shows, hides
   * and turns the KHR_lights_punctual lights (called by the setters).
   */
  update() {
    for (const e of this.entries) {
      const { coefficients, lights } = this.shownLighting(e.plan);
      e.plugin.setCoefficients(coefficients);
      e.plugin.setLights(lights);
    }
    for (const p of this.punctual) {
      const { visible, rotation } = this.punctualState(p);
      p.object.setEnabled(visible);
      // The node's rotation relative to the asset's root is R · W0 (W0 as loaded): locally
      // P⁻¹ · R · P · q0, P the rotation of the node's parent below the asset's root (glTF axes).
      const R = Quaternion.FromArray(matrixToQuaternion(rotation));
      p.node.rotationQuaternion = Quaternion.Inverse(p.parentRotation).multiply(R).multiply(p.parentRotation).multiply(p.rotation0);
      p.node.computeWorldMatrix(true);
    }
    // A scene re-binds a material's uniforms only when another material was bound in between.
    this._scene?.resetCachedMaterial();
  }

  /** The DirectionalLights of the asset's `"light"` lights (KHR_lights_punctual). */
  listLights() {
    return this.punctual.map((p) => p.object);
  }

  /**
   * Lets the asset's `"light"` lights cast shadows onto the SH-lit meshes (which cast and receive
   * them): a ShadowGenerator per light (percentage-closer filtering, `mapSize` texels per side),
   * its frustum fitted to the casters by Babylon. `ShadowGenerator` is passed in (from
   * `@babylonjs/core/Lights/Shadows/shadowGenerator.js`, with its scene component imported), so
   * the extension imports no shadow code an application does not use. Returns the generators.
   */
  enableShadows(ShadowGenerator, { mapSize = 2048, bias = 0.0005, normalBias = 0.01 } = {}) {
    const meshes = [...new Set(this.entries.map((e) => e.mesh))];
    return this.listLights().map((light) => {
      light.autoUpdateExtends = true;
      light.autoCalcShadowZBounds = true;
      const g = new ShadowGenerator(mapSize, light);
      g.usePercentageCloserFiltering = true;
      g.filteringQuality = ShadowGenerator.QUALITY_HIGH;
      g.bias = bias;
      g.normalBias = normalBias;
      for (const m of meshes) {
        g.addShadowCaster(m, false);
        m.receiveShadows = true;
      }
      return g;
    });
  }

  /** World-space bounds `{ min, max }` (Vector3) of the SH-lit meshes' vertices. */
  bounds() {
    const min = new Vector3(Infinity, Infinity, Infinity), max = new Vector3(-Infinity, -Infinity, -Infinity);
    const v = new Vector3();
    for (const { mesh } of this.entries) {
      const m = mesh.computeWorldMatrix(true);
      const p = mesh.getVerticesData('position');
      for (let i = 0; p && i < p.length; i += 3) {
        Vector3.TransformCoordinatesFromFloatsToRef(p[i], p[i + 1], p[i + 2], m, v);
        min.minimizeInPlace(v);
        max.maximizeInPlace(v);
      }
    }
    return { min, max };
  }
}

/**
 * The {@link SHRadianceTransfer} of a loaded asset: pass the result of ImportMeshAsync /
 * LoadAssetContainerAsync, its `meshes`, or its root mesh (`__root__`). Null if it has none.
 */
export function getSHRadianceTransfer(loaded) {
  const meshes = loaded?.meshes ?? (Array.isArray(loaded) ? loaded : [loaded]);
  for (const m of meshes) {
    for (let n = m; n; n = n.parent) if (n.metadata?.shRadianceTransfer) return n.metadata.shRadianceTransfer;
  }
  return null;
}

/**
 * The loader extension (created by Babylon's glTF loader for every asset that lists
 * EXT_sh_radiance_transfer in `extensionsUsed`). Options, through the loader's
 * `extensionOptions.EXT_sh_radiance_transfer`: `enabled` (false: load the asset without SH),
 * `clampNegative` (default true: max(Σ L_i g_i, 0), README "Shading"), `directLights` (default:
 * whether the asset has `"light"` lights: the SH materials add the diffuse part of Babylon's
 * punctual lights), `foldLights` (default true: lights that cannot be shown as baked or punctual
 * lights are added to the SH coefficients, {@link SHControl}), `onLoaded(control)`.
 */
export class EXT_sh_radiance_transfer {
  constructor(loader) {
    this.name = EXTENSION_NAME;
    this._loader = loader;
    this.enabled = loader.isExtensionUsed(EXTENSION_NAME);
    this._options = loader.parent?.extensionOptions?.[EXTENSION_NAME] ?? {};
    this._control = null;
    this._materials = new Map();
    this._bound = new WeakSet();
  }

  dispose() {
    this._loader = null;
    this._materials.clear();
  }

  onLoading() {
    const root = this._loader.gltf.extensions?.[EXTENSION_NAME];
    try {
      this._control = new SHRadianceTransfer(root, { foldLights: this._options.foldLights !== false });
      if (this._control.environments.length === 0) throw new Error('the root extension has no environments');
      const environments = this._control.environments;
      this._directLights = this._options.directLights ?? environments.some((e) => e.lights.some((l) => l.mode === 'light' && l.node !== undefined));
    } catch (e) {
      console.warn(`${EXTENSION_NAME}: ignoring the extension: ${e.message}`);
      this._control = null;
    }
  }

  async onReady() {
    const control = this._control;
    if (!control) return;
    control._scene = this._loader.babylonScene;
    // "light" lights: the DirectionalLight Babylon's KHR_lights_punctual loader parented to the
    // light's node.
    const gltf = this._loader.gltf;
    control.environments.forEach((env, e) => {
      env.lights.forEach((l, j) => {
        if (l.mode !== 'light' || l.node === undefined) return;
        const node = gltf.nodes?.[l.node]?._babylonTransformNode;
        const light = node && control._scene.lights.find((x) => x.parent === node && x.getClassName() === 'DirectionalLight');
        if (!light) {
          console.warn(`${EXTENSION_NAME}: light ${j} of environment ${e}: node ${l.node} has no directional light; the light is shown in the SH coefficients`);
          return;
        }
        // The parent's rotation below the asset's root (__root__, which converts handedness).
        const parentRotation = Quaternion.Identity();
        for (let o = node.parent; o && o !== this._loader.rootBabylonMesh; o = o.parent) {
          parentRotation.copyFrom((o.rotationQuaternion ?? Quaternion.FromEulerVector(o.rotation)).multiply(parentRotation));
        }
        const rotation0 = (node.rotationQuaternion ?? Quaternion.FromEulerVector(node.rotation)).clone();
        control.punctual.push({ environment: e, light: j, node, object: light, rotation0, parentRotation });
      });
    });
    control.update();
    const root = this._loader.rootBabylonMesh;
    if (root) root.metadata = { ...(root.metadata ?? {}), shRadianceTransfer: control };
    this._options.onLoaded?.(control);
  }

  /** Loads the primitive as Babylon does, then binds its coefficient attributes and SH material. */
  _loadMeshPrimitiveAsync(context, name, node, mesh, primitive, assign) {
    const ext = primitive.extensions?.[EXTENSION_NAME];
    if (!ext || !this._control) return null;
    return this._loader._loadMeshPrimitiveAsync(context, name, node, mesh, primitive, assign).then(async (babylonMesh) => {
      await this._bind(context, mesh, primitive, ext, babylonMesh);
      return babylonMesh;
    });
  }

  async _bind(context, mesh, primitive, ext, babylonMesh) {
    const control = this._control;
    const gltf = this._loader.gltf;
    const where = `mesh ${mesh.index}${mesh.name ? ` (${mesh.name})` : ''} primitive ${primitive.index}`;
    const skip = (msg) => {
      control.skipped.push({ mesh: babylonMesh, primitive: where, error: msg });
      console.warn(`${EXTENSION_NAME}: ${where}: ${msg}; keeping its material`);
    };
    const root = gltf.extensions?.[EXTENSION_NAME];
    const { plan, error } = planPrimitive(ext, root, primitive, gltf.accessors);
    if (error) return skip(error);
    // An instance of a mesh several nodes share draws with its source mesh's buffers and material.
    const source = babylonMesh.sourceMesh ?? babylonMesh;
    if (this._bound.has(source)) {
      const first = control.entries.find((e) => e.mesh === source);
      if (first) control.entries.push({ ...first, mesh: babylonMesh });
      return;
    }
    const original = source.material;
    if (!original || original.getClassName?.() !== 'PBRMaterial') {
      return skip(`material is a ${original?.getClassName?.() ?? 'missing material'}, not a PBRMaterial (e.g. OpenPBR)`);
    }
    if (original.unlit) return skip('material is unlit (KHR_materials_unlit)');
    // Vertex attribute budget (WebGL 2 guarantees 16): shade the most whole bands that fit.
    const material = primitive.material !== undefined ? gltf.materials?.[primitive.material] : undefined;
    const instanced = (gltf.nodes ?? []).filter((n) => n.mesh === mesh.index).length > 1;
    const limit = this._loader.babylonScene.getEngine().getCaps().maxVertexAttribs ?? 16;
    const available = limit - otherAttributes(primitive, material, instanced);
    const bands = bandsThatFit(plan, available);
    const needed = attributesForBands(plan, plan.bands);
    if (bands < plan.bands) {
      const other = packingThatFits(plan, available);
      const fix = plan.packing === 'texcoord' && other
        ? `bake with --pack custom (${other.attributes} attributes) to shade all ${plan.bands} bands`
        : `bake with fewer bands (--bands ${Math.max(1, bands)}) or fewer other attributes`;
      const what = `${needed} coefficient attributes ("${plan.packing}" packing, ${plan.channels} channel${plan.channels > 1 ? 's' : ''}) do not fit in the ${available} of this GPU's ${limit} vertex attributes the rest of the primitive leaves`;
      if (bands === 0) return skip(`${what}; ${fix}`);
      const warning = `${what}; shading the first ${bands} of ${plan.bands} bands; ${fix}`;
      control.reduced.push({ mesh: babylonMesh, primitive: where, warning });
      console.warn(`${EXTENSION_NAME}: ${where}: ${warning}`);
    }
    const attributes = attributesForBands(plan, bands);
    // Baked lights whose values lie past a reduced prefix are not bound: the control then
    // shows them in the coefficients (or drops them, foldLights: false).
    const shaded = { ...plan, lights: plan.lights.filter((l) => l.attribute < attributes) };
    try {
      for (let k = 0; k < attributes; k++) {
        const index = plan.accessors[k];
        const accessor = gltf.accessors[index];
        const buffer = await this._loader._loadVertexAccessorAsync(`/accessors/${index}`, accessor, attributeKind(k));
        source.setVerticesBuffer(buffer, false);
      }
    } catch (e) {
      return skip(`cannot load coefficient attribute ${plan.attributes[attributes - 1]}: ${e.message}`);
    }
    // Quantization scales and offsets are per primitive, so a quantized plan gets its own material.
    const quantized = plan.quantization ? `:q${plan.accessors.join(',')}` : '';
    const lit = shaded.lights.map((l) => `${l.environment}.${l.light}@${l.attribute}.${l.component}`).join(',');
    const key = `${original.uniqueId}:${bands}:${plan.channels}:${plan.packing}:${plan.environment}${quantized}:${lit}`;
    let made = this._materials.get(key);
    if (!made) {
      const clone = original.clone(`${original.name || 'material'} (SH)`);
      if (this._directLights) clone.brdf.baseDiffuseModel = BRDF_DIFFUSE_MODEL_LAMBERT;
      const shader = {
        bands,
        components: plan.components,
        channels: plan.channels,
        attributes,
        quantized: !!plan.quantization,
        clampNegative: this._options.clampNegative !== false,
        lights: shaded.lights,
        directLights: this._directLights,
      };
      const plugin = new SHRadianceTransferMaterialPlugin(clone, shader, dequantizationUniforms(plan));
      made = { material: clone, plugin };
      this._materials.set(key, made);
    }
    this._bound.add(source);
    source.material = made.material;
    control.entries.push({ mesh: babylonMesh, primitive: where, plan: shaded, bands, material: made.material, original, plugin: made.plugin });
  }
}

/**
 * Registers the loader extension with Babylon's glTF loader (idempotent; importing this module
 * does it, as importing one of Babylon's own extensions does).
 */
export function registerSHRadianceTransfer() {
  unregisterGLTFExtension(EXTENSION_NAME);
  registerGLTFExtension(EXTENSION_NAME, true, (loader) => new EXT_sh_radiance_transfer(loader));
}

registerSHRadianceTransfer();
