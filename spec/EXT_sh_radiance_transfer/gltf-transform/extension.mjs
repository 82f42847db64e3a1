// EXT_sh_radiance_transfer for glTF-Transform: the extension class, built over the caller's copy
// of @gltf-transform/core (see index.mjs for the usual import and config.mjs for the CLI).
//
// How the bake is kept through transforms (README.md, "How it works"):
// * The root object (environments) is an `SHEnvironments` property on the Root. A light's `node`
//   (the KHR_lights_punctual light of a "light" mode light) is a reference to that Node, so it
//   follows the node through steps that renumber nodes, and is written with its new index.
// * Each primitive object is an `SHTransfer` property on the Primitive. Primitives whose objects
//   are equal share one property.
// * While the asset is in memory, the coefficient sets are primitive attributes under private
//   custom names `_SHRT_<key>_<k>`, k = attribute index in coefficient order, <key> a hash of the
//   primitive object. Every transform that carries attributes per vertex (weld, dedup, unweld,
//   join, simplify, reorder, …) carries them; `prune` keeps custom attributes (it removes only
//   TEXCOORD sets no material samples); `join` merges only primitives whose names, so whose
//   objects, are equal; and a primitive that a transform rebuilt without its extension property
//   gets it back from the key.
// * On write the sets get their spec names back (`TEXCOORD_k` after the primitive's own sets, or
//   the original custom names), each primitive object lists them (a baked light's `attribute`
//   too: it names value channels·n² + k of the packing rule), and a primitive whose sets are
//   no longer in a form eq. (15) describes (e.g. after `quantize`) is re-expressed as normalized
//   UNSIGNED_SHORT with a fresh offset/scale per value. A primitive that lost some of its sets
//   loses the rest and its object, with a warning: nothing anonymous is written.

export const EXT_SH_RADIANCE_TRANSFER = 'EXT_sh_radiance_transfer';

/** Prefix of the private in-memory attribute names. */
const PREFIX = '_SHRT_';
const NAME_RE = /^_SHRT_([0-9a-z]+)_(\d+)$/;

const FLOAT = 5126;
const UNSIGNED_BYTE = 5121;
const UNSIGNED_SHORT = 5123;

/** Components per attribute for a packing (spec eq. 10). */
function componentsOf(packing) {
  if (packing === 'texcoord') return 2;
  if (packing === 'custom') return 4;
  return 0;
}

/** JSON with object keys sorted, so equal objects give equal strings. */
function canonicalJson(value) {
  if (Array.isArray(value)) return `[${value.map(canonicalJson).join(',')}]`;
  if (value && typeof value === 'object') {
    return `{${Object.keys(value)
      .sort()
      .map((k) => `${JSON.stringify(k)}:${canonicalJson(value[k])}`)
      .join(',')}}`;
  }
  return JSON.stringify(value);
}

/** 64-bit FNV-1a of a string, as base-36 text (two 32-bit halves). */
function hashKey(text) {
  let h1 = 0x811c9dc5;
  let h2 = 0x01000193 ^ text.length;
  for (let i = 0; i < text.length; i++) {
    const c = text.charCodeAt(i);
    h1 = Math.imul(h1 ^ c, 0x01000193) >>> 0;
    h2 = Math.imul(h2 ^ c, 0x5bd1e995) >>> 0;
  }
  return h1.toString(36) + h2.toString(36);
}

/**
 * Values per vertex, and attributes, of a primitive object (spec eq. 10, 13): `coefficients`
 * channels·n² coefficient values, then one value per baked light (`lights`, README "Lights").
 */
export function layoutOf(def) {
  const channels = def.channels ?? 1;
  const coefficients = channels * def.bands * def.bands;
  const values = coefficients + (Array.isArray(def.lights) ? def.lights.length : 0);
  const c = componentsOf(def.packing);
  return { channels, coefficients, values, components: c, attributes: Math.ceil(values / c) };
}

/** Where baked light k of a primitive object is stored: value channels·n² + k (eq. 10). */
function lightSlot(layout, k) {
  const value = layout.coefficients + k;
  return { attribute: Math.floor(value / layout.components), component: value % layout.components };
}

/**
 * Checks one primitive object against the spec (README "Extending Primitives") and the
 * primitive's JSON; throws an Error naming the JSON pointer and the problem.
 */
function checkPrimitiveDef(def, primDef, json, ptr, environments) {
  const environmentCount = environments.length;
  const fail = (what) => {
    throw new Error(`${EXT_SH_RADIANCE_TRANSFER}: ${ptr}/extensions/${EXT_SH_RADIANCE_TRANSFER}: ${what}`);
  };
  if (!def || typeof def !== 'object' || Array.isArray(def)) fail('not an object');
  if (!Number.isInteger(def.bands) || def.bands < 1) fail(`bands ${JSON.stringify(def.bands)} is not an integer ≥ 1`);
  if (!componentsOf(def.packing)) fail(`unknown packing ${JSON.stringify(def.packing)}`);
  if (def.channels !== undefined && def.channels !== 1 && def.channels !== 3) fail(`channels ${JSON.stringify(def.channels)} is not 1 or 3`);
  if (!Number.isInteger(def.environment) || def.environment < 0 || def.environment >= environmentCount) {
    fail(`environment ${JSON.stringify(def.environment)} is not an index into the ${environmentCount} root environments`);
  }
  const layout = layoutOf(def);
  const names = def.attributes;
  if (!Array.isArray(names) || names.length !== layout.attributes) {
    fail(`attributes must list ${layout.attributes} names for ${layout.values} values in ${def.packing} packing`);
  }
  if (new Set(names).size !== names.length) fail('attributes repeats a name');
  if (def.lights !== undefined && !Array.isArray(def.lights)) fail('lights is not an array');
  (def.lights ?? []).forEach((l, k) => {
    const at = lightSlot(layout, k);
    if (l?.attribute !== names[at.attribute] || l?.component !== at.component) {
      fail(`lights[${k}] names ${JSON.stringify(l?.attribute)} component ${l?.component}, but value ${layout.coefficients + k} is component ${at.component} of ${names[at.attribute]} (eq. 10)`);
    }
    if (environments[l.environment]?.lights?.[l.light]?.mode !== 'baked') {
      fail(`lights[${k}]: light ${l.light} of environment ${l.environment} is not a baked light`);
    }
  });
  const q = def.quantization;
  if (q !== undefined) {
    if (q.componentType !== UNSIGNED_SHORT && q.componentType !== UNSIGNED_BYTE) fail(`quantization.componentType ${q.componentType} is not 5123 or 5121`);
    if (!Array.isArray(q.offset) || q.offset.length !== layout.values || !Array.isArray(q.scale) || q.scale.length !== layout.values) {
      fail(`quantization offset and scale must hold ${layout.values} numbers each`);
    }
  }
  const attrs = primDef.attributes || {};
  const vertexCount = json.accessors?.[attrs.POSITION]?.count;
  const type = layout.components === 2 ? 'VEC2' : 'VEC4';
  for (const name of names) {
    if (typeof name !== 'string' || NAME_RE.test(name)) fail(`attribute name ${JSON.stringify(name)} is not allowed`);
    if (attrs[name] === undefined) fail(`attribute ${name} is not on the primitive`);
    const acc = json.accessors?.[attrs[name]];
    if (!acc) fail(`attribute ${name}: accessor ${attrs[name]} does not exist`);
    const wantType = q ? q.componentType : FLOAT;
    const wantNormalized = !!q;
    if (acc.type !== type || acc.componentType !== wantType || !!acc.normalized !== wantNormalized) {
      fail(
        `attribute ${name}: accessor ${attrs[name]} is ${acc.type} ${acc.componentType}${acc.normalized ? ' normalized' : ''}, ` +
          `expected ${type} ${wantType}${wantNormalized ? ' normalized' : ''}`,
      );
    }
    if (vertexCount !== undefined && acc.count !== vertexCount) fail(`attribute ${name}: count ${acc.count} is not the vertex count ${vertexCount}`);
  }
}

/**
 * Builds the extension's classes over `core` (the module object of @gltf-transform/core 4.x).
 * The classes must come from the same copy of core as the Document and the transforms that use
 * them, so the factory takes it instead of importing one.
 */
export function defineEXTSHRadianceTransfer(core) {
  const { Extension, ExtensionProperty, PropertyType, RefMap } = core;

  /**
   * The root object: `environments` and any further fields, as read, without the lights' `node`
   * indices, which are references to the Nodes ({@link SHEnvironments#getLightNode}).
   */
  class SHEnvironments extends ExtensionProperty {
    static EXTENSION_NAME = EXT_SH_RADIANCE_TRANSFER;
    init() {
      this.extensionName = EXT_SH_RADIANCE_TRANSFER;
      this.propertyType = 'SHEnvironments';
      this.parentTypes = [PropertyType.ROOT];
    }
    getDefaults() {
      // lightKeys: the lights that were given a node, so that one whose node is gone is said.
      return Object.assign(super.getDefaults(), { def: { environments: [] }, lightNodes: new RefMap(), lightKeys: [] });
    }
    /** The root object as JSON (a copy), the lights without `node`. */
    getDef() {
      return structuredClone(this.get('def'));
    }
    /** Sets the root object; a light's `node` must be set with {@link SHEnvironments#setLightNode}. */
    setDef(def) {
      const copy = structuredClone(def);
      for (const e of copy.environments ?? []) for (const l of e.lights ?? []) delete l.node;
      return this.set('def', copy);
    }
    /** The environments: name, source, basis, bands, coefficients ([r, g, b] × n²), rotation, window, lights. */
    listEnvironments() {
      return this.getDef().environments ?? [];
    }
    /** The Node holding the KHR_lights_punctual light of light `light` of environment `environment` ("light" mode), or null. */
    getLightNode(environment, light) {
      return this.getRefMap('lightNodes', `${environment}/${light}`);
    }
    setLightNode(environment, light, node) {
      const key = `${environment}/${light}`;
      const keys = this.get('lightKeys').filter((k) => k !== key);
      return this.set('lightKeys', node ? [...keys, key] : keys).setRefMap('lightNodes', key, node);
    }
  }

  /**
   * One primitive object without its `attributes` list (which is derived on write); for
   * `"custom"` packing the original attribute names are kept in `names`.
   */
  class SHTransfer extends ExtensionProperty {
    static EXTENSION_NAME = EXT_SH_RADIANCE_TRANSFER;
    init() {
      this.extensionName = EXT_SH_RADIANCE_TRANSFER;
      this.propertyType = 'SHTransfer';
      this.parentTypes = [PropertyType.PRIMITIVE];
    }
    getDefaults() {
      return Object.assign(super.getDefaults(), { def: {}, key: '' });
    }
    /**
     * The primitive object (transfer, bands, packing, environment, samples, lights, …) without
     * `attributes` and without each baked light's `attribute`, which are derived on write.
     */
    getDef() {
      const def = structuredClone(this.get('def'));
      delete def.names;
      return def;
    }
    /** @internal Record with `names`, and its key. */
    _setRecord(record) {
      return this.set('def', structuredClone(record)).set('key', hashKey(canonicalJson(record)));
    }
    /** @internal */
    _record() {
      return this.get('def');
    }
    getKey() {
      return this.get('key');
    }
    getBands() {
      return this.get('def').bands;
    }
    getChannels() {
      return this.get('def').channels ?? 1;
    }
    getPacking() {
      return this.get('def').packing;
    }
    getQuantization() {
      const q = this.get('def').quantization;
      return q ? structuredClone(q) : null;
    }
    /** Number of coefficient attributes (spec eq. 10). */
    getAttributeCount() {
      return layoutOf(this.get('def')).attributes;
    }
    /** The in-memory name of coefficient attribute k. */
    attributeName(k) {
      return `${PREFIX}${this.getKey()}_${k}`;
    }
    /** The primitive's coefficient accessors in coefficient order (null where one is missing). */
    listAttributes(prim) {
      return Array.from({ length: this.getAttributeCount() }, (_, k) => prim.getAttribute(this.attributeName(k)));
    }
  }

  class EXTSHRadianceTransfer extends Extension {
    static EXTENSION_NAME = EXT_SH_RADIANCE_TRANSFER;
    extensionName = EXT_SH_RADIANCE_TRANSFER;
    prewriteTypes = [PropertyType.ACCESSOR];

    /** Creates the root property; attach it with `document.getRoot().setExtension(name, p)`. */
    createEnvironments(def) {
      const p = new SHEnvironments(this.document.getGraph());
      return def ? p.setDef(def) : p;
    }

    /**
     * The SHTransfer for a primitive object (`attributes` ignored; for custom packing pass the
     * names as `names`), shared with every primitive whose object is equal.
     */
    createTransfer(def) {
      const record = structuredClone(def);
      delete record.attributes;
      if (record.packing !== 'custom') delete record.names;
      for (const l of record.lights ?? []) delete l.attribute;
      const key = hashKey(canonicalJson(record));
      const found = this._findTransfer(key);
      return found ?? new SHTransfer(this.document.getGraph())._setRecord(record);
    }

    _findTransfer(key) {
      for (const p of this.properties) if (p instanceof SHTransfer && p.getKey() === key) return p;
      return null;
    }

    /**
     * Coefficients of a primitive as read (spec eq. 15 applied): `{ bands, channels, values,
     * data }` with `values` numbers per vertex, channels·n² coefficients and then one per baked
     * light, vertex-major in `data`; null when the primitive has no transfer.
     */
    readCoefficients(prim) {
      const sets = coefficientSets(prim);
      if (sets.size !== 1) return null;
      const [key, accessors] = [...sets][0];
      const transfer = this._findTransfer(key);
      if (!transfer) return null;
      const layout = layoutOf(transfer._record());
      const data = decode(accessors, layout, transfer._record().quantization);
      return data && { bands: transfer.getBands(), channels: layout.channels, values: layout.values, data };
    }

    /** @hidden */
    read(context) {
      const json = context.jsonDoc.json;
      const rootDef = json.extensions?.[EXT_SH_RADIANCE_TRANSFER];
      if (rootDef) {
        if (!Array.isArray(rootDef.environments) || rootDef.environments.length === 0) {
          throw new Error(`${EXT_SH_RADIANCE_TRANSFER}: /extensions/${EXT_SH_RADIANCE_TRANSFER}: environments must be a non-empty array`);
        }
        const environments = this.createEnvironments(rootDef);
        rootDef.environments.forEach((e, ei) => {
          (e?.lights ?? []).forEach((l, j) => {
            if (l?.node === undefined) return;
            const node = context.nodes[l.node];
            if (!node) {
              throw new Error(`${EXT_SH_RADIANCE_TRANSFER}: /extensions/${EXT_SH_RADIANCE_TRANSFER}/environments/${ei}/lights/${j}: node ${l.node} does not exist`);
            }
            environments.setLightNode(ei, j, node);
          });
        });
        this.document.getRoot().setExtension(EXT_SH_RADIANCE_TRANSFER, environments);
      }
      (json.meshes || []).forEach((meshDef, mi) => {
        (meshDef.primitives || []).forEach((primDef, pi) => {
          const def = primDef.extensions?.[EXT_SH_RADIANCE_TRANSFER];
          if (!def) return;
          const ptr = `/meshes/${mi}/primitives/${pi}`;
          checkPrimitiveDef(def, primDef, json, ptr, rootDef?.environments ?? []);
          const record = structuredClone(def);
          delete record.attributes;
          if (def.packing === 'custom') record.names = def.attributes.slice();
          for (const l of record.lights ?? []) delete l.attribute;
          const transfer = this.createTransfer(record);
          const prim = context.meshes[mi].listPrimitives()[pi];
          def.attributes.forEach((name, k) => {
            const accessor = prim.getAttribute(name);
            prim.setAttribute(name, null);
            prim.setAttribute(transfer.attributeName(k), accessor);
          });
          prim.setExtension(EXT_SH_RADIANCE_TRANSFER, transfer);
        });
      });
      return this;
    }

    /**
     * @hidden Before accessors are written, brings every primitive back to a form the spec
     * describes (see the file comment).
     */
    prewrite(_context, _type) {
      // One warning per reason, naming its primitives.
      const said = new Map();
      const warn = (why, where) => said.set(why, [...(said.get(why) ?? []), where]);
      const root = this.document.getRoot();
      root.listMeshes().forEach((mesh, mi) => {
        mesh.listPrimitives().forEach((prim, pi) => {
          const where = `mesh ${mi}${mesh.getName() ? ` "${mesh.getName()}"` : ''} primitive ${pi}`;
          const own = prim.getExtension(EXT_SH_RADIANCE_TRANSFER);
          const sets = coefficientSets(prim);
          const drop = (why) => {
            for (const [, accessors] of sets) for (const [name] of accessors) prim.setAttribute(name, null);
            prim.setExtension(EXT_SH_RADIANCE_TRANSFER, null);
            warn(`${why}; the transfer and its remaining coefficient attributes are removed (re-bake to restore them)`, where);
          };
          if (sets.size === 0) {
            if (own) drop('an earlier step removed the coefficient attributes');
            return;
          }
          if (sets.size > 1) return drop('coefficient sets of several transfers on one primitive');
          const [key, accessors] = [...sets][0];
          const transfer = this._findTransfer(key);
          if (!transfer) return drop('coefficient attributes of no known transfer');
          const record = transfer._record();
          const layout = layoutOf(record);
          const position = prim.getAttribute('POSITION');
          const vertexCount = position ? position.getCount() : -1;
          for (let k = 0; k < layout.attributes; k++) {
            const a = accessors.get(transfer.attributeName(k));
            if (!a) return drop('an earlier step removed some of the coefficient attributes');
            if (a.getElementSize() !== layout.components) return drop('an earlier step changed the type of a coefficient attribute');
            if (a.getCount() !== vertexCount) return drop('a coefficient attribute does not have one element per vertex');
          }
          if (accessors.size !== layout.attributes) return drop('more coefficient attributes than the transfer lists');
          // A transform that rebuilt the primitive (join) did not copy its extension property.
          if (own !== transfer) prim.setExtension(EXT_SH_RADIANCE_TRANSFER, transfer);
          if (!conforms(accessors, record.quantization)) {
            const float = this._reexpress(prim, transfer, accessors);
            warn(
              'an earlier step (quantize?) changed the storage of the coefficients; re-expressed as ' +
                (float ? 'FLOAT' : "normalized UNSIGNED_SHORT with a per-value offset and scale (spec eq. 15), keeping that step's rounding"),
              where,
            );
          }
        });
      });
      const logger = this.document.getLogger();
      for (const [why, list] of said) {
        const named = list.length > 3 ? `${list.slice(0, 3).join(', ')} and ${list.length - 3} more` : list.join(', ');
        logger.warn(`${EXT_SH_RADIANCE_TRANSFER}: ${list.length} primitive${list.length > 1 ? 's' : ''} (${named}): ${why}.`);
      }
      return this;
    }

    /** Re-stores a primitive's coefficients as FLOAT (all sets float) or eq. (15) u16; true for FLOAT. */
    _reexpress(prim, transfer, accessors) {
      const record = transfer._record();
      const layout = layoutOf(record);
      const ordered = Array.from({ length: layout.attributes }, (_, k) => accessors.get(transfer.attributeName(k)));
      const data = decode(new Map(ordered.map((a, k) => [String(k), a])), layout, record.quantization, true);
      const allFloat = ordered.every((a) => a.getComponentType() === FLOAT);
      const next = structuredClone(record);
      delete next.quantization;
      const n = data.length / layout.values;
      const c = layout.components;
      const arrays = ordered.map(() => (allFloat ? new Float32Array(n * c) : new Uint16Array(n * c)));
      if (allFloat) {
        for (let v = 0; v < n; v++) for (let k = 0; k < layout.values; k++) arrays[Math.floor(k / c)][v * c + (k % c)] = data[v * layout.values + k];
      } else {
        const offset = new Array(layout.values).fill(Infinity);
        const scale = new Array(layout.values).fill(-Infinity);
        for (let v = 0; v < n; v++) {
          for (let k = 0; k < layout.values; k++) {
            const g = data[v * layout.values + k];
            offset[k] = Math.min(offset[k], g);
            scale[k] = Math.max(scale[k], g);
          }
        }
        for (let k = 0; k < layout.values; k++) {
          if (!Number.isFinite(offset[k])) offset[k] = scale[k] = 0;
          else scale[k] -= offset[k];
        }
        for (let v = 0; v < n; v++) {
          for (let k = 0; k < layout.values; k++) {
            const g = data[v * layout.values + k];
            const q = scale[k] > 0 ? Math.round(((g - offset[k]) / scale[k]) * 65535) : 0;
            arrays[Math.floor(k / c)][v * c + (k % c)] = Math.min(65535, Math.max(0, q));
          }
        }
        next.quantization = { componentType: UNSIGNED_SHORT, offset, scale };
      }
      const target = this.createTransfer(next);
      ordered.forEach((old, k) => {
        const fresh = this.document
          .createAccessor(old.getName())
          .setType(old.getType())
          .setArray(arrays[k])
          .setNormalized(!allFloat)
          .setBuffer(old.getBuffer() ?? this.document.getRoot().listBuffers()[0] ?? null);
        prim.setAttribute(transfer.attributeName(k), null);
        prim.setAttribute(target.attributeName(k), fresh);
        if (old.listParents().every((p) => p === this.document.getRoot())) old.dispose();
      });
      prim.setExtension(EXT_SH_RADIANCE_TRANSFER, target);
      return allFloat;
    }

    /** @hidden */
    write(context) {
      const json = context.jsonDoc.json;
      const root = this.document.getRoot();
      const environments = root.getExtension(EXT_SH_RADIANCE_TRANSFER);
      let primitives = 0;
      for (const mesh of root.listMeshes()) {
        const mi = context.meshIndexMap.get(mesh);
        if (mi === undefined) continue;
        mesh.listPrimitives().forEach((prim, pi) => {
          const transfer = prim.getExtension(EXT_SH_RADIANCE_TRANSFER);
          if (!transfer) return;
          const primDef = json.meshes[mi].primitives[pi];
          const record = transfer._record();
          const layout = layoutOf(record);
          const attrs = primDef.attributes;
          let names;
          if (record.packing === 'custom') {
            names = record.names ?? Array.from({ length: layout.attributes }, (_, k) => `_SH_TRANSFER_${k}`);
          } else {
            // The next free TEXCOORD sets after the primitive's own (spec "Packing").
            let base = 0;
            for (const name of Object.keys(attrs)) {
              const m = /^TEXCOORD_(\d+)$/.exec(name);
              if (m) base = Math.max(base, Number(m[1]) + 1);
            }
            names = Array.from({ length: layout.attributes }, (_, k) => `TEXCOORD_${base + k}`);
          }
          names.forEach((name, k) => {
            const from = transfer.attributeName(k);
            if (name in attrs) {
              throw new Error(`${EXT_SH_RADIANCE_TRANSFER}: /meshes/${mi}/primitives/${pi}: attribute ${name} is already used by another attribute`);
            }
            attrs[name] = attrs[from];
            delete attrs[from];
          });
          const def = structuredClone(record);
          delete def.names;
          def.attributes = names;
          if (def.lights) {
            def.lights = def.lights.map((l, k) => {
              const at = lightSlot(layout, k);
              return { attribute: names[at.attribute], component: at.component, environment: l.environment, light: l.light };
            });
          }
          primDef.extensions = primDef.extensions || {};
          primDef.extensions[EXT_SH_RADIANCE_TRANSFER] = orderDef(def);
          primitives++;
        });
      }
      if (environments) {
        const def = environments.getDef();
        const lost = [];
        for (const key of environments.get('lightKeys')) {
          const [ei, j] = key.split('/').map(Number);
          const light = def.environments?.[ei]?.lights?.[j];
          const node = environments.getLightNode(ei, j);
          const index = node ? context.nodeIndexMap.get(node) : undefined;
          if (!light) continue;
          if (index === undefined) lost.push(key);
          else light.node = index;
        }
        if (lost.length) {
          this.document.getLogger().warn(`${EXT_SH_RADIANCE_TRANSFER}: the nodes of lights ${lost.join(', ')} (environment/light) are not written; the lights are written without node.`);
        }
        json.extensions = json.extensions || {};
        json.extensions[EXT_SH_RADIANCE_TRANSFER] = def;
      } else if (primitives > 0) {
        throw new Error(`${EXT_SH_RADIANCE_TRANSFER}: ${primitives} primitives carry a transfer but the root object with the environments is missing`);
      }
      return this;
    }
  }

  return { EXTSHRadianceTransfer, SHEnvironments, SHTransfer };
}

/** The spec's property order, for readable output. */
function orderDef(def) {
  const order = ['transfer', 'bands', 'packing', 'attributes', 'environment', 'samples', 'channels', 'bounces', 'quantization', 'sampler', 'importance', 'seed', 'lights'];
  const out = {};
  for (const k of order) if (k in def) out[k] = def[k];
  for (const k of Object.keys(def)) if (!(k in out)) out[k] = def[k];
  return out;
}

/** The primitive's in-memory coefficient attributes: Map key → Map(name → accessor). */
function coefficientSets(prim) {
  const sets = new Map();
  for (const name of prim.listSemantics()) {
    const m = NAME_RE.exec(name);
    if (!m) continue;
    if (!sets.has(m[1])) sets.set(m[1], new Map());
    sets.get(m[1]).set(name, prim.getAttribute(name));
  }
  return sets;
}

/** Whether the accessors are stored as the record says (FLOAT, or its normalized componentType). */
function conforms(accessors, quantization) {
  for (const a of accessors.values()) {
    if (quantization) {
      if (a.getComponentType() !== quantization.componentType || !a.getNormalized()) return false;
    } else if (a.getComponentType() !== FLOAT || a.getNormalized()) {
      return false;
    }
  }
  return true;
}

/**
 * Values per vertex (vertex-major Float64Array) of accessors in coefficient order (map
 * iteration order, or sorted by the k in their names): g = offset + scale·q with a quantization
 * record (eq. 15), else the accessor's (normalized-decoded) values.
 */
function decode(accessors, layout, quantization, inOrder = false) {
  const list = inOrder
    ? [...accessors.values()]
    : [...accessors.entries()].sort((a, b) => Number(NAME_RE.exec(a[0])[2]) - Number(NAME_RE.exec(b[0])[2])).map((e) => e[1]);
  if (list.length !== layout.attributes) return null;
  const n = list[0].getCount();
  const c = layout.components;
  const out = new Float64Array(n * layout.values);
  const el = [];
  list.forEach((a, ai) => {
    for (let v = 0; v < n; v++) {
      a.getElement(v, el);
      for (let j = 0; j < c; j++) {
        const k = ai * c + j;
        if (k >= layout.values) break;
        out[v * layout.values + k] = quantization ? quantization.offset[k] + quantization.scale[k] * el[j] : el[j];
      }
    }
  });
  return out;
}
