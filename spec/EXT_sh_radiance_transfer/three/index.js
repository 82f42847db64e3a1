// EXT_sh_radiance_transfer for three.js: a GLTFLoader plugin that lights baked primitives with
// their precomputed radiance transfer (../README.md, eq. 9):
//
//     L_out = baseColor · max(Σ_i L_i g_i, 0)  (+ emissive)
//
// or, for an RGB transfer ("channels": 3, e.g. interreflected with coloured albedo; eq. 13), per
// channel c: L_out,c = baseColor_c · max(Σ_i L_i,c g_{3i+c}, 0).
//
// Each baked primitive's material (MeshStandardMaterial / MeshPhysicalMaterial from GLTFLoader) is
// cloned and patched with onBeforeCompile: the vertex shader evaluates Σ L_i g_i from the attributes
// the extension lists (eq. 10), and the fragment shader replaces all of three.js's lighting (lights,
// IBL, specular, ambient occlusion) by baseColor × that radiance. Base colour keeps its factor,
// texture and COLOR_0; emissive is kept; tone mapping and output colour space are three.js's own.
//
// Environment lights (README "Lights", eq. 25): a "baked" light adds E·t in the vertex shader, t
// the value its slot names, E its irradiance while its environment is shown unrotated. A "light"
// light is the DirectionalLight GLTFLoader makes from KHR_lights_punctual (intensity = E in
// three.js's physical units); the patched material keeps three.js's direct light loop, shadows
// included, as the Lambert term baseColor · E · max(n·d, 0)/π, and the control turns the light's
// node with setRotation and hides it while another environment is shown.
//
//     const loader = new GLTFLoader().register((parser) => new SHRadianceTransferPlugin(parser));
//     const gltf = await loader.loadAsync('scene.glb');
//     scene.add(gltf.scene); // gltf.userData.shRadianceTransfer.setRotation(quaternion) etc.

import { Box3, Matrix3, Quaternion, Vector2, Vector3, Vector4 } from 'three';
import {
  EXTENSION_NAME,
  SHControl,
  dequantizationUniforms,
  matrixToQuaternion,
  planPrimitive,
  quaternionToMatrix,
  radianceExpression,
} from './sh.js';

export * from './sh.js';
export { framing } from './framing.js';

/** three.js names of glTF attributes (GLTFLoader's ATTRIBUTES table; others are lower-cased). */
const THREE_ATTRIBUTE_NAMES = {
  POSITION: 'position',
  NORMAL: 'normal',
  TANGENT: 'tangent',
  TEXCOORD_0: 'uv',
  TEXCOORD_1: 'uv1',
  TEXCOORD_2: 'uv2',
  TEXCOORD_3: 'uv3',
  COLOR_0: 'color',
  WEIGHTS_0: 'skinWeight',
  JOINTS_0: 'skinIndex',
};

/** The name GLTFLoader gives a glTF attribute (TEXCOORD_4 → texcoord_4, _SH_TRANSFER_0 → _sh_transfer_0). */
export function threeAttributeName(gltfName) {
  return THREE_ATTRIBUTE_NAMES[gltfName] || gltfName.toLowerCase();
}

/** Converts a three.js Quaternion / Matrix3 / Matrix4, a [x, y, z, w] quaternion or a row-major 3×3 array to a row-major 3×3 array. */
function toRowMajor3(r) {
  if (r == null) return [1, 0, 0, 0, 1, 0, 0, 0, 1];
  if (r.isQuaternion) return quaternionToMatrix([r.x, r.y, r.z, r.w]);
  if (r.isMatrix4) r = new Matrix3().setFromMatrix4(r);
  if (r.isMatrix3) {
    const e = r.elements; // column-major
    return [e[0], e[3], e[6], e[1], e[4], e[7], e[2], e[5], e[8]];
  }
  if (Array.isArray(r) && r.length === 4) return quaternionToMatrix(r);
  if (Array.isArray(r) && r.length === 9) return r.slice();
  throw new Error('rotation must be a Quaternion, Matrix3, Matrix4, [x,y,z,w] or row-major 3×3 array');
}

/**
 * Run-time control of the SH lighting of one loaded asset: `gltf.userData.shRadianceTransfer`
 * (`setEnvironment`, `setRotation`, `setRotationY` from {@link SHControl}). `entries`: meshes lit
 * by SH, `{ mesh, plan, material, original, uniform }`. Rotations may also be three.js
 * Quaternion, Matrix3 or Matrix4 (its rotation part).
 */
export class SHRadianceTransfer extends SHControl {
  toRowMajor3(rotation) {
    return toRowMajor3(rotation);
  }

  /** Switches between the SH materials (true) and the asset's original materials (false). */
  setEnabled(enabled) {
    this._enabled = !!enabled;
    for (const e of this.entries) e.mesh.material = this._enabled ? e.material : e.original;
  }

  /**
   * Re-uploads the coefficients and baked-light irradiances of every SH material, and shows,
   * hides and turns the KHR_lights_punctual lights (called by the setters).
   */
  update() {
    for (const e of this.entries) {
      const { coefficients: c, lights } = this.shownLighting(e.plan);
      e.uniform.value.forEach((v, i) => (c[i] ? v.set(c[i][0], c[i][1], c[i][2]) : v.set(0, 0, 0)));
      e.lightUniform?.value.forEach((v, j) => v.set(...lights[j]));
    }
    for (const p of this.punctual) {
      const { visible, rotation } = this.punctualState(p);
      p.object.visible = visible;
      // The node's rotation relative to the asset's root is R · W0 (W0 as loaded): locally
      // P⁻¹ · R · P · q0, P the rotation of the node's parent relative to the asset's root.
      const R = new Quaternion(...matrixToQuaternion(rotation));
      p.node.quaternion.copy(p.parentRotation).invert().multiply(R).multiply(p.parentRotation).multiply(p.rotation0);
      p.node.updateMatrixWorld(true);
    }
    if (this._shadows) this._fitShadows();
  }

  /** The DirectionalLights of the asset's `"light"` lights (KHR_lights_punctual). */
  listLights() {
    return this.punctual.map((p) => p.object);
  }

  /**
   * Lets the asset's `"light"` lights cast shadows onto the SH-lit meshes (which cast and receive
   * them): each light's orthographic shadow camera is fitted around the meshes' bounds, again
   * after every rotation. Set `renderer.shadowMap.enabled = true` as well. `mapSize`: shadow map
   * texels per side; `bias`, `normalBias` (in shadow texels), `radius`: three.js's shadow settings.
   */
  enableShadows({ mapSize = 2048, bias = -0.0005, normalBias = 1.5, radius = 1 } = {}) {
    this._shadows = { normalBias, box: this.bounds() };
    for (const { mesh } of this.entries) {
      mesh.castShadow = true;
      mesh.receiveShadow = true;
    }
    for (const light of this.listLights()) {
      light.castShadow = true;
      light.shadow.mapSize.set(mapSize, mapSize);
      light.shadow.bias = bias;
      light.shadow.radius = radius;
      light.shadow.map?.dispose();
      light.shadow.map = null;
    }
    this._fitShadows();
  }

  _fitShadows() {
    const { box } = this._shadows;
    if (box.isEmpty()) return;
    const corners = [];
    for (let c = 0; c < 8; c++) corners.push(new Vector3(c & 1 ? box.max.x : box.min.x, c & 2 ? box.max.y : box.min.y, c & 4 ? box.max.z : box.min.z));
    for (const light of this.listLights()) {
      light.updateMatrixWorld(true);
      light.target.updateMatrixWorld(true);
      const camera = light.shadow.camera;
      light.shadow.updateMatrices(light);
      const lo = new Vector3(Infinity, Infinity, Infinity), hi = new Vector3(-Infinity, -Infinity, -Infinity);
      for (const p of corners) {
        const v = p.clone().applyMatrix4(camera.matrixWorldInverse);
        lo.min(v);
        hi.max(v);
      }
      const pad = 0.01 * lo.distanceTo(hi);
      camera.left = lo.x - pad;
      camera.right = hi.x + pad;
      camera.bottom = lo.y - pad;
      camera.top = hi.y + pad;
      // The camera looks down its −Z: depth is −z.
      camera.near = -hi.z - pad;
      camera.far = -lo.z + pad;
      camera.updateProjectionMatrix();
      const texel = Math.max(camera.right - camera.left, camera.top - camera.bottom) / light.shadow.mapSize.x;
      light.shadow.normalBias = this._shadows.normalBias * texel;
    }
  }

  /** World-space bounds of the SH-lit meshes' vertices (what `shbake render` frames). */
  bounds(target = new Box3()) {
    target.makeEmpty();
    const v = new Vector3();
    for (const { mesh } of this.entries) {
      mesh.updateWorldMatrix(true, false);
      const pos = mesh.geometry.getAttribute('position');
      for (let i = 0; i < pos.count; i++) target.expandByPoint(v.fromBufferAttribute(pos, i).applyMatrix4(mesh.matrixWorld));
    }
    return target;
  }
}

/**
 * Makes the SH-lit copy of `original` for a primitive plan; `uniform.value` holds the n² vec3
 * coefficients. Throws if three.js's shader chunks changed so the patch no longer applies.
 */
export function makeSHMaterial(original, plan, { clampNegative = true, directLights = false } = {}) {
  const material = original.clone();
  material.name = `${original.name || 'material'} (SH)`;
  // Diffuse only: no IBL, no AO, no light map, no physical layers (README "Shading").
  material.envMap = null;
  material.aoMap = null;
  material.lightMap = null;
  if (material.isMeshPhysicalMaterial) {
    for (const k of ['clearcoat', 'sheen', 'transmission', 'iridescence', 'anisotropy', 'dispersion']) {
      if (k in material) material[k] = 0;
    }
  }
  const n2 = plan.bands * plan.bands;
  const uniform = { value: Array.from({ length: n2 }, () => new Vector3()) };
  const slots = plan.lights ?? [];
  const lightUniform = slots.length ? { value: slots.map(() => new Vector3()) } : null;
  const type = plan.components === 2 ? 'vec2' : 'vec4';
  let decls = plan.attributes.map((_, k) => `attribute ${type} shTransfer${k};`).join('\n');
  if (lightUniform) decls += `\nuniform vec3 shLights[ ${slots.length} ];`;
  // Quantized storage (README eq. 15): three.js hands normalized UNSIGNED_SHORT/BYTE attributes
  // to the GPU as normalized (GLTFLoader copies accessor.normalized to the BufferAttribute), so
  // the shader sees q ∈ [0, 1] and dequantizes each attribute with per-primitive uniforms.
  const deq = dequantizationUniforms(plan);
  const K = plan.attributes.length;
  let dequantize = '';
  const extraUniforms = {};
  if (deq) {
    const vec = (a) => (plan.components === 2 ? new Vector2(a[0], a[1]) : new Vector4(a[0], a[1], a[2], a[3]));
    extraUniforms.shScale = { value: deq.scale.map(vec) };
    extraUniforms.shOffset = { value: deq.offset.map(vec) };
    decls += `\nuniform ${type} shScale[ ${K} ];\nuniform ${type} shOffset[ ${K} ];`;
    dequantize = plan.attributes.map((_, k) => `${type} shG${k} = shOffset[ ${k} ] + shScale[ ${k} ] * shTransfer${k};`).join('\n\t') + '\n\t';
  }
  const expr = radianceExpression(plan.bands, plan.components, plan.channels, deq ? 'shG' : 'shTransfer', slots);
  const clamp = clampNegative ? 'max( vSHRadiance, vec3( 0.0 ) )' : 'vSHRadiance';
  const replace = (src, needle, text, what) => {
    if (!src.includes(needle)) throw new Error(`${EXTENSION_NAME}: three.js ${what} has no ${needle}`);
    return src.replace(needle, text);
  };
  material.onBeforeCompile = (shader) => {
    shader.uniforms.shEnv = uniform;
    if (lightUniform) shader.uniforms.shLights = lightUniform;
    Object.assign(shader.uniforms, extraUniforms);
    let vs = shader.vertexShader;
    vs = replace(vs, '#include <common>', `#include <common>\nuniform vec3 shEnv[ ${n2} ];\n${decls}\nvarying vec3 vSHRadiance;`, 'vertex shader');
    vs = replace(vs, '#include <begin_vertex>', `#include <begin_vertex>\n\t${dequantize}vSHRadiance = ${expr};`, 'vertex shader');
    shader.vertexShader = vs;
    let fs = shader.fragmentShader;
    fs = replace(fs, '#include <common>', '#include <common>\nvarying vec3 vSHRadiance;', 'fragment shader');
    if (directLights) {
      // "light" lights (eq. 25): three.js's direct light loop (directional, point and spot lights,
      // with its shadows in directLight.color) accumulates the irradiance E·max(n·d, 0) times the
      // Lambert 1/π alone; the base colour multiplies it below. No specular, no (1 − F) layering,
      // no area lights: the transfer models a diffuse surface.
      fs = replace(
        fs,
        '#include <lights_physical_pars_fragment>',
        [
          '#include <lights_physical_pars_fragment>',
          'void RE_Direct_SH( const in IncidentLight directLight, const in vec3 geometryPosition, const in vec3 geometryNormal, const in vec3 geometryViewDir, const in vec3 geometryClearcoatNormal, const in PhysicalMaterial material, inout ReflectedLight reflectedLight ) {',
          '\treflectedLight.directDiffuse += saturate( dot( geometryNormal, directLight.direction ) ) * directLight.color * RECIPROCAL_PI;',
          '}',
          '#undef RE_Direct',
          '#define RE_Direct RE_Direct_SH',
          '#undef RE_Direct_RectArea',
        ].join('\n'),
        'fragment shader',
      );
    }
    // After three.js's light accumulation: discard it and keep baseColor × Σ L_i g_i (eq. 9 / 13),
    // plus baseColor × the direct irradiance/π of "light" lights (eq. 25).
    fs = replace(
      fs,
      '#include <aomap_fragment>',
      [
        directLights ? 'reflectedLight.directDiffuse *= diffuseColor.rgb;' : 'reflectedLight.directDiffuse = vec3( 0.0 );',
        'reflectedLight.directSpecular = vec3( 0.0 );',
        'reflectedLight.indirectSpecular = vec3( 0.0 );',
        `reflectedLight.indirectDiffuse = diffuseColor.rgb * ${clamp};`,
      ].join('\n\t'),
      'fragment shader',
    );
    shader.fragmentShader = fs;
  };
  const lightKey = slots.map((l) => `${l.attribute}.${l.component}`).join(',');
  material.customProgramCacheKey = () => `${EXTENSION_NAME}:${plan.bands}:${plan.channels}:${plan.packing}:${!!deq}:${clampNegative}:${lightKey}:${directLights}`;
  material.userData = { ...material.userData, shRadianceTransfer: { bands: plan.bands, channels: plan.channels, packing: plan.packing, lights: slots.length, directLights } };
  return { material, uniform, lightUniform };
}

/**
 * GLTFLoader plugin: `loader.register((parser) => new SHRadianceTransferPlugin(parser, options))`.
 * Options: `clampNegative` (default true: the fragment shader uses max(Σ L_i g_i, 0), README
 * "Shading"); `directLights` (default: whether the asset has `"light"` lights): the SH materials
 * add the diffuse part of three.js's punctual lights (these, and any the application adds);
 * `foldLights` (default true): lights that cannot be shown as baked or punctual lights are added
 * to the SH coefficients ({@link SHControl}). After loading, `gltf.userData.shRadianceTransfer`
 * is an {@link SHRadianceTransfer}.
 */
export class SHRadianceTransferPlugin {
  constructor(parser, options = {}) {
    this.parser = parser;
    this.name = EXTENSION_NAME;
    this.options = options;
  }

  async afterRoot(gltf) {
    const parser = this.parser;
    const json = parser.json;
    const root = json.extensions?.[EXTENSION_NAME];
    if (!root) return;
    let control;
    try {
      control = new SHRadianceTransfer(root, { foldLights: this.options.foldLights !== false });
    } catch (e) {
      console.warn(`${EXTENSION_NAME}: ignoring the extension: ${e.message}`);
      return;
    }
    gltf.userData.shRadianceTransfer = control;
    const meshes = [];
    for (const scene of gltf.scenes) scene.traverse((o) => o.isMesh && meshes.push(o));
    // "light" lights: the DirectionalLight GLTFLoader made for each light's node (the node object
    // itself when the light is all the node holds, else its child).
    const nodeObjects = new Map();
    for (const scene of gltf.scenes) {
      scene.traverse((o) => {
        const n = parser.associations.get(o)?.nodes;
        if (n !== undefined && !nodeObjects.has(n)) nodeObjects.set(n, o);
      });
    }
    control.environments.forEach((env, e) => {
      env.lights.forEach((l, j) => {
        if (l.mode !== 'light' || l.node === undefined) return;
        const node = nodeObjects.get(l.node);
        const light = node?.isDirectionalLight ? node : node?.children.find((c) => c.isDirectionalLight);
        if (!light) {
          console.warn(`${EXTENSION_NAME}: light ${j} of environment ${e}: node ${l.node} has no directional light; the light is shown in the SH coefficients`);
          return;
        }
        // The parent's rotation relative to the asset's root (the scene object).
        const parentRotation = new Quaternion();
        for (let o = node.parent; o && !gltf.scenes.includes(o); o = o.parent) parentRotation.premultiply(o.quaternion);
        control.punctual.push({ environment: e, light: j, node, object: light, rotation0: node.quaternion.clone(), parentRotation });
      });
    });
    const directLights = this.options.directLights ?? control.punctual.length > 0;
    // EXT_mesh_gpu_instancing: GLTFLoader replaces a node's primitives by InstancedMeshes that
    // carry only the node's association (one primitive: the InstancedMesh is the node object;
    // several: they are the first children of the node's Group, in primitive order).
    const instanced = (mesh) => {
      if (!mesh.isInstancedMesh) return undefined;
      let node = parser.associations.get(mesh)?.nodes;
      let primitive = 0;
      if (node === undefined && mesh.parent?.isGroup) {
        node = parser.associations.get(mesh.parent)?.nodes;
        primitive = mesh.parent.children.indexOf(mesh);
      }
      const meshIndex = json.nodes?.[node]?.mesh;
      const count = json.meshes?.[meshIndex]?.primitives?.length ?? 0;
      return primitive >= 0 && primitive < count ? { meshes: meshIndex, primitives: primitive } : undefined;
    };
    const materials = new Map(); // original material uuid + plan key → { material, uniform }
    for (const mesh of meshes) {
      let assoc = parser.associations.get(mesh);
      if (assoc?.meshes === undefined || assoc?.primitives === undefined) assoc = instanced(mesh);
      if (!assoc || assoc.meshes === undefined || assoc.primitives === undefined) continue;
      const primitive = json.meshes?.[assoc.meshes]?.primitives?.[assoc.primitives];
      const ext = primitive?.extensions?.[EXTENSION_NAME];
      if (!ext) continue;
      const where = `mesh ${assoc.meshes} primitive ${assoc.primitives}`;
      const { plan, error } = planPrimitive(ext, root, primitive, json.accessors);
      const skip = (msg) => {
        control.skipped.push({ mesh, primitive: where, error: msg });
        console.warn(`${EXTENSION_NAME}: ${where}: ${msg}; keeping its material`);
      };
      if (error) {
        skip(error);
        continue;
      }
      if (!mesh.material?.isMeshStandardMaterial || Array.isArray(mesh.material)) {
        skip('material is not a MeshStandardMaterial (e.g. KHR_materials_unlit)');
        continue;
      }
      // Bind by the extension's attribute list: find the geometry attribute GLTFLoader made from
      // each accessor (by identity; by GLTFLoader's naming rule if a decoder replaced it).
      const geometry = mesh.geometry;
      let missing = null;
      for (let k = 0; k < plan.attributes.length; k++) {
        const accessor = await parser.getDependency('accessor', plan.accessors[k]);
        let attr = Object.values(geometry.attributes).find((a) => a === accessor);
        attr ??= geometry.getAttribute(threeAttributeName(plan.attributes[k]));
        if (!attr || attr.itemSize !== plan.components || attr.count !== geometry.getAttribute('position')?.count) {
          missing = plan.attributes[k];
          break;
        }
        geometry.setAttribute(`shTransfer${k}`, attr);
      }
      if (missing) {
        skip(`attribute ${missing} not found on the loaded geometry`);
        continue;
      }
      // Quantization scales and offsets are per primitive, so a quantized plan gets its own material.
      const quantized = plan.quantization ? `:q${plan.accessors.join(',')}` : '';
      const lit = plan.lights.map((l) => `${l.environment}.${l.light}@${l.attribute}.${l.component}`).join(',');
      const key = `${mesh.material.uuid}:${plan.bands}:${plan.channels}:${plan.packing}:${plan.environment}${quantized}:${lit}`;
      let made = materials.get(key);
      if (!made) {
        made = makeSHMaterial(mesh.material, plan, { ...this.options, directLights });
        materials.set(key, made);
      }
      control.entries.push({ mesh, plan, material: made.material, original: mesh.material, uniform: made.uniform, lightUniform: made.lightUniform });
      mesh.material = made.material;
    }
    control.update();
  }
}

