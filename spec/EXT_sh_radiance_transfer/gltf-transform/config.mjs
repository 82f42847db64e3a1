// glTF-Transform CLI configuration that adds EXT_sh_radiance_transfer to the CLI's own extensions:
//
//   gltf-transform <command> in.glb out.glb --config path/to/config.mjs
//
// The classes are built over the CLI's own copy of @gltf-transform/core (see resolve.mjs), and the
// extension list starts from the CLI's ALL_EXTENSIONS, which a config's list replaces.
import { defineEXTSHRadianceTransfer } from './extension.mjs';
import { importFrom } from './resolve.mjs';

const core = await importFrom('@gltf-transform/core');
const { ALL_EXTENSIONS } = await importFrom('@gltf-transform/extensions');
const { EXTSHRadianceTransfer } = defineEXTSHRadianceTransfer(core);

export default { extensions: [...ALL_EXTENSIONS, EXTSHRadianceTransfer] };
