// Example page for the EXT_sh_radiance_transfer Babylon.js loader extension.
//
// Query parameters:
//   model=URL    baked .glb/.gltf (default /out/scene.glb, i.e. `shbake bake samples/scene.gltf -o out/scene.glb`)
//   hdr=URL      equirectangular .hdr for the comparison view (default /samples/default_env.hdr)
//   rotateY=DEG  initial lighting rotation about +Y
//   foldLights=0 drop environment lights that cannot be shown as baked or punctual lights instead
//                of adding them to the SH coefficients (SHControl)
//   shadows=0    no shadow maps for the asset's KHR_lights_punctual lights ("light" mode)
//   webgpu=1     render with Babylon's WebGPU engine (the plugin's WGSL) instead of WebGL 2 (GLSL)
//   test=1       one view only, w×h pixels (w, h parameters), no antialiasing, shbake's preview
//                camera (src/render/camera.rs) and no controls; exposes window.shbake for a test.
import { Engine } from '@babylonjs/core/Engines/engine.js';
import { Scene } from '@babylonjs/core/scene.js';
import { FreeCamera } from '@babylonjs/core/Cameras/freeCamera.js';
import { ArcRotateCamera } from '@babylonjs/core/Cameras/arcRotateCamera.js';
import { Color4 } from '@babylonjs/core/Maths/math.color.js';
import { Vector3 } from '@babylonjs/core/Maths/math.vector.js';
import { Viewport } from '@babylonjs/core/Maths/math.viewport.js';
import { ImageProcessingConfiguration } from '@babylonjs/core/Materials/imageProcessingConfiguration.js';
import { ImportMeshAsync } from '@babylonjs/core/Loading/sceneLoader.js';
import { ShadowGenerator } from '@babylonjs/core/Lights/Shadows/shadowGenerator.js';
import '@babylonjs/core/Lights/Shadows/shadowGeneratorSceneComponent.js';
import { registerBuiltInLoaders } from '@babylonjs/loaders/dynamic.js';
import { framing, getSHRadianceTransfer, attributeKind, attributesForBands, EXTENSION_NAME } from './index.js';

const params = new URLSearchParams(location.search);
const test = params.has('test');
const webgpu = params.get('webgpu') === '1';
const modelUrl = params.get('model') ?? '/out/scene.glb';
const hdrUrl = params.get('hdr') ?? '/samples/default_env.hdr';
const status = document.getElementById('status');

registerBuiltInLoaders();

async function makeEngine(canvas, antialias) {
  // Exact sRGB encoding: shbake's CPU preview (src/render/tone.rs) and three.js use the IEC
  // 61966-2-1 curve, Babylon's default is x^(1/2.2).
  const options = { antialias, preserveDrawingBuffer: test, stencil: false, useExactSrgbConversions: true, adaptToDeviceRatio: !test };
  if (webgpu) {
    const { WebGPUEngine } = await import('@babylonjs/core/Engines/webgpuEngine.js');
    const engine = new WebGPUEngine(canvas, options);
    await engine.initAsync();
    return engine;
  }
  return new Engine(canvas, antialias, options, !test);
}

/** A right-handed scene (glTF axes are world axes) with shbake's output stage: ACES, exposure 1. */
function makeScene(engine) {
  const scene = new Scene(engine);
  scene.useRightHandedSystem = true;
  scene.clearColor = new Color4(0, 0, 0, 1);
  const ip = scene.imageProcessingConfiguration;
  ip.toneMappingEnabled = true;
  ip.toneMappingType = ImageProcessingConfiguration.TONEMAPPING_ACES;
  // three.js's ACESFilmicToneMapping (which `shbake render` reproduces) scales by exposure / 0.6
  // before the same RRT+ODT fit; Babylon's ACES does not.
  ip.exposure = 1 / 0.6;
  ip.contrast = 1;
  return scene;
}

/** Points `camera` like `shbake render` (framing.js) at the box for `aspect`. */
function applyFraming(camera, bounds, aspect) {
  const f = framing(bounds.min.asArray().map(Math.fround), bounds.max.asArray().map(Math.fround), aspect);
  camera.fov = (f.fov * Math.PI) / 180;
  camera.fovMode = 0; // Camera.FOVMODE_VERTICAL_FIXED
  camera.minZ = f.near;
  camera.maxZ = f.far;
  camera.upVector = new Vector3(...f.up);
  camera.position = new Vector3(...f.eye);
  camera.setTarget(new Vector3(...f.target));
  return f;
}

async function main() {
  const canvas = document.createElement('canvas');
  document.body.appendChild(canvas);
  if (test) {
    document.body.classList.add('test');
    const w = Number(params.get('w') ?? 480), h = Number(params.get('h') ?? 360);
    canvas.width = w;
    canvas.height = h;
    canvas.style.width = `${w}px`;
    canvas.style.height = `${h}px`;
  } else {
    canvas.style.width = '100vw';
    canvas.style.height = '100vh';
  }
  const engine = await makeEngine(canvas, !test);
  const scene = makeScene(engine);
  const extensionOptions = { [EXTENSION_NAME]: { foldLights: params.get('foldLights') !== '0' } };
  const result = await ImportMeshAsync(modelUrl, scene, { pluginOptions: { gltf: { extensionOptions } } });
  const sh = getSHRadianceTransfer(result);
  if (!sh) throw new Error(`${modelUrl} has no ${EXTENSION_NAME}`);
  const bounds = sh.bounds();
  // "light" mode: the sun is a KHR_lights_punctual DirectionalLight, shadowed by a shadow map.
  const shadows = params.get('shadows') !== '0' && sh.listLights().length > 0;
  if (shadows) sh.enableShadows(ShadowGenerator);
  if (params.has('rotateY')) sh.setRotationY(Number(params.get('rotateY')));

  if (test) {
    const camera = new FreeCamera('shbake preview', new Vector3(0, 0, 1), scene);
    const f = applyFraming(camera, bounds, engine.getRenderWidth() / engine.getRenderHeight());
    await scene.whenReadyAsync();
    const render = () => scene.render();
    render();
    status.remove();
    window.shbake = {
      camera: f,
      engine: webgpu ? 'WebGPU' : 'WebGL2',
      shaderLanguage: sh.entries[0]?.material.shaderLanguage === 1 ? 'WGSL' : 'GLSL',
      primitives: sh.entries.length,
      lights: sh.listLights().length,
      shadows,
      skipped: sh.skipped.map((s) => `${s.primitive}: ${s.error}`),
      reduced: sh.reduced.map((s) => `${s.primitive}: ${s.warning}`),
      environments: sh.environments.map((e) => e.name),
      setRotationY: (deg) => (sh.setRotationY(deg), render()),
      setEnvironment: (env) => (sh.setEnvironment(env), render()),
      // For each SH-lit mesh: the glTF attribute each shTransferK buffer was loaded from, its
      // element size and whether Babylon kept it normalized integer storage.
      bound: sh.entries.map(({ mesh, plan, bands }) =>
        Array.from({ length: attributesForBands(plan, bands) }, (_, k) => {
          const vb = mesh.getVertexBuffer(attributeKind(k));
          return { gltfName: plan.attributes[k], size: vb?.getSize(), type: vb?.type, normalized: vb?.normalized };
        }),
      ),
      bands: sh.entries.map((e) => e.bands),
      // Per SH-lit mesh, the irradiance each baked-light slot is shaded with; per punctual light,
      // whether it is enabled and its world direction towards the light (+Z of its node).
      shownLights: () => sh.entries.map((e) => Array.from({ length: e.plugin.lightIrradiance.length / 3 }, (_, j) => Array.from(e.plugin.lightIrradiance.subarray(3 * j, 3 * j + 3)))),
      punctual: () => sh.punctual.map((p) => ({ visible: p.object.isEnabled(), direction: Vector3.TransformNormal(new Vector3(0, 0, 1), p.node.getWorldMatrix()).normalize().asArray() })),
    };
    window.shbakeReady = true;
    return;
  }

  // Interactive: left SH-lit, right the same asset with its own materials under Babylon's IBL.
  const { HDRCubeTexture } = await import('@babylonjs/core/Materials/Textures/hdrCubeTexture.js');
  const scene2 = makeScene(engine);
  scene2.autoClear = false;
  const plain = await ImportMeshAsync(modelUrl, scene2);
  // The .hdr holds the sun already: the asset's own KHR_lights_punctual sun would count it twice.
  for (const l of plain.lights ?? []) l.setEnabled(false);
  scene2.environmentTexture = new HDRCubeTexture(hdrUrl, scene2, 256, false, true, false, true);
  const cameras = [scene, scene2].map((s, i) => {
    const c = new ArcRotateCamera(`view ${i}`, 0, 0, 1, Vector3.Zero(), s);
    c.viewport = new Viewport(0.5 * i, 0, 0.5, 1);
    return c;
  });
  const frame = () => {
    const aspect = (0.5 * engine.getRenderWidth()) / engine.getRenderHeight();
    for (const c of cameras) {
      const f = applyFraming(c, bounds, aspect);
      c.setTarget(new Vector3(...f.target));
      c.setPosition(new Vector3(...f.eye));
    }
  };
  frame();
  cameras[0].attachControl(canvas, true);
  // The right view follows the left one.
  scene.onBeforeRenderObservable.add(() => {
    cameras[1].alpha = cameras[0].alpha;
    cameras[1].beta = cameras[0].beta;
    cameras[1].radius = cameras[0].radius;
    cameras[1].target.copyFrom(cameras[0].target);
  });
  window.addEventListener('resize', () => (engine.resize(), frame()));
  const rot = document.getElementById('rot');
  const setRot = () => {
    const deg = Number(rot.value);
    document.getElementById('deg').textContent = `${deg}°`;
    sh.setRotationY(deg);
  };
  rot.value = params.get('rotateY') ?? '0';
  rot.addEventListener('input', setRot);
  setRot();
  document.getElementById('sh').addEventListener('change', (e) => sh.setEnabled(e.target.checked));
  await Promise.all([scene.whenReadyAsync(), scene2.whenReadyAsync()]);
  status.remove();
  engine.runRenderLoop(() => {
    scene.render();
    scene2.render();
  });
  window.shbakeReady = true;
}

main().catch((e) => {
  status.textContent = `error: ${e.message}`;
  window.shbakeError = String(e.stack || e) + (e.innerError ? `\ncaused by: ${e.innerError.stack ?? e.innerError}` : "");
  console.error(e);
});
