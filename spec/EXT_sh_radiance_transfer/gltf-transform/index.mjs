// EXT_sh_radiance_transfer for glTF-Transform 4.x.
//
//   import { EXTSHRadianceTransfer } from 'gltf-transform-ext-sh-radiance-transfer';
//   const io = new NodeIO().registerExtensions([...ALL_EXTENSIONS, EXTSHRadianceTransfer]);
//
// The classes extend @gltf-transform/core as this package resolves it (its peer dependency);
// used from a source checkout without its own node_modules, they extend the copy that the
// running program resolves. `defineEXTSHRadianceTransfer(core)` builds them over a given copy.
import { defineEXTSHRadianceTransfer } from './extension.mjs';
import { importFrom } from './resolve.mjs';

async function loadCore() {
  try {
    return await import('@gltf-transform/core');
  } catch (e) {
    if (e?.code !== 'ERR_MODULE_NOT_FOUND') throw e;
    return importFrom('@gltf-transform/core');
  }
}

export { EXT_SH_RADIANCE_TRANSFER, defineEXTSHRadianceTransfer, layoutOf } from './extension.mjs';
export const { EXTSHRadianceTransfer, SHEnvironments, SHTransfer } = defineEXTSHRadianceTransfer(await loadCore());
