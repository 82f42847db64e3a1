// Example page for the EXT_sh_radiance_transfer three.js plugin.
//
// Query parameters:
//   model=URL    baked .glb/.gltf (default /out/scene.glb, i.e. `shbake bake samples/scene.gltf -o out/scene.glb`)
//   hdr=URL      equirectangular .hdr for the comparison view (default /samples/default_env.hdr)
//   rotateY=DEG  initial lighting rotation about +Y
//   foldLights=0 drop environment lights that cannot be shown as baked or punctual lights instead
//                of adding them to the SH coefficients (SHControl)
//   shadows=0    no shadow maps for the asset's KHR_lights_punctual lights ("light" mode)
//   test=1       one view only, w×h pixels (w, h parameters), no antialiasing, shbake's preview
//                camera (src/render/camera.rs) and no controls; exposes window.shbake for a test.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { HDRLoader } from 'three/addons/loaders/HDRLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { SHRadianceTransferPlugin, framing, threeAttributeName } from './index.js';

const params = new URLSearchParams(location.search);
const test = params.has('test');
const modelUrl = params.get('model') ?? '/out/scene.glb';
const hdrUrl = params.get('hdr') ?? '/samples/default_env.hdr';
const status = document.getElementById('status');

function makeRenderer(antialias) {
  const renderer = new THREE.WebGLRenderer({ antialias, preserveDrawingBuffer: test });
  renderer.setClearColor(0x000000, 1);
  renderer.shadowMap.enabled = true;
  renderer.shadowMap.type = THREE.PCFShadowMap;
  // The output stage shbake's CPU preview reproduces (src/render/tone.rs).
  renderer.toneMapping = THREE.ACESFilmicToneMapping;
  renderer.toneMappingExposure = 1;
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  return renderer;
}

function applyFraming(camera, box, aspect) {
  const f = framing(box.min.toArray().map(Math.fround), box.max.toArray().map(Math.fround), aspect);
  camera.fov = f.fov;
  camera.aspect = aspect;
  camera.near = f.near;
  camera.far = f.far;
  camera.up.set(...f.up);
  camera.position.set(...f.eye);
  camera.lookAt(...f.target);
  camera.updateProjectionMatrix();
  return f;
}

async function main() {
  const options = { foldLights: params.get('foldLights') !== '0' };
  const loader = new GLTFLoader().register((parser) => new SHRadianceTransferPlugin(parser, options));
  const gltf = await loader.loadAsync(modelUrl);
  const sh = gltf.userData.shRadianceTransfer;
  if (!sh) throw new Error(`${modelUrl} has no EXT_sh_radiance_transfer`);
  const scene = new THREE.Scene();
  scene.add(gltf.scene);
  scene.updateMatrixWorld(true);
  const box = sh.bounds();
  // "light" mode: the sun is a KHR_lights_punctual DirectionalLight, shadowed by a shadow map.
  const shadows = params.get('shadows') !== '0' && sh.listLights().length > 0;
  if (shadows) sh.enableShadows();
  if (params.has('rotateY')) sh.setRotationY(Number(params.get('rotateY')));

  if (test) {
    document.body.classList.add('test');
    const w = Number(params.get('w') ?? 480), h = Number(params.get('h') ?? 360);
    const renderer = makeRenderer(false);
    renderer.setPixelRatio(1);
    renderer.setSize(w, h);
    document.body.appendChild(renderer.domElement);
    const camera = new THREE.PerspectiveCamera();
    const f = applyFraming(camera, box, w / h);
    const render = () => renderer.render(scene, camera);
    render();
    status.remove();
    window.shbake = {
      camera: f,
      primitives: sh.entries.length,
      lights: sh.listLights().length,
      shadows,
      skipped: sh.skipped.map((s) => `${s.primitive}: ${s.error}`),
      environments: sh.environments.map((e) => e.name),
      setRotationY: (deg) => (sh.setRotationY(deg), render()),
      setEnvironment: (env) => (sh.setEnvironment(env), render()),
      // For each SH-lit mesh: the GLTFLoader attribute names the shTransferK aliases point at.
      bound: sh.entries.map(({ mesh, plan }) =>
        plan.attributes.map((gltfName, k) => ({
          gltfName,
          threeName: Object.entries(mesh.geometry.attributes).find(
            ([n, a]) => n !== `shTransfer${k}` && a === mesh.geometry.getAttribute(`shTransfer${k}`),
          )?.[0],
          expected: threeAttributeName(gltfName),
        })),
      ),
      shown: () => sh.entries.map((e) => e.uniform.value.map((v) => v.toArray())),
      // Per SH-lit mesh, the irradiance each baked-light slot is shaded with; per punctual light,
      // whether it is visible and its world direction towards the light (+Z of its node).
      shownLights: () => sh.entries.map((e) => e.lightUniform?.value.map((v) => v.toArray()) ?? []),
      punctual: () => sh.punctual.map((p) => ({ visible: p.object.visible, direction: new THREE.Vector3(0, 0, 1).transformDirection(p.node.matrixWorld).toArray() })),
    };
    window.shbakeReady = true;
    return;
  }

  // Interactive: left SH-lit, right the same asset with its own materials under three.js IBL.
  const renderer = makeRenderer(true);
  renderer.setPixelRatio(window.devicePixelRatio);
  document.body.appendChild(renderer.domElement);
  const plain = await new GLTFLoader().loadAsync(modelUrl);
  // The .hdr holds the sun already: the asset's own KHR_lights_punctual sun would count it twice.
  plain.scene.traverse((o) => o.isLight && (o.visible = false));
  const scene2 = new THREE.Scene();
  scene2.add(plain.scene);
  const hdr = await new HDRLoader().loadAsync(hdrUrl);
  hdr.mapping = THREE.EquirectangularReflectionMapping;
  const pmrem = new THREE.PMREMGenerator(renderer);
  scene2.environment = pmrem.fromEquirectangular(hdr).texture;
  hdr.dispose();
  pmrem.dispose();

  const camera = new THREE.PerspectiveCamera();
  const controls = new OrbitControls(camera, renderer.domElement);
  const resize = () => {
    const w = window.innerWidth, h = window.innerHeight;
    renderer.setSize(w, h);
    const f = applyFraming(camera, box, w / 2 / h);
    controls.target.set(...f.target);
    controls.update();
  };
  window.addEventListener('resize', resize);
  resize();

  const rot = document.getElementById('rot');
  const setRot = () => {
    const deg = Number(rot.value);
    document.getElementById('deg').textContent = `${deg}°`;
    sh.setRotationY(deg);
    // three.js rotates its environment map lookup by the same R (L(R⁻¹ω)).
    scene2.environmentRotation.set(0, (deg * Math.PI) / 180, 0);
  };
  rot.value = params.get('rotateY') ?? '0';
  rot.addEventListener('input', setRot);
  setRot();
  document.getElementById('sh').addEventListener('change', (e) => sh.setEnabled(e.target.checked));
  status.remove();

  renderer.setScissorTest(true);
  renderer.setAnimationLoop(() => {
    const w = window.innerWidth, h = window.innerHeight, half = Math.floor(w / 2);
    renderer.setViewport(0, 0, half, h);
    renderer.setScissor(0, 0, half, h);
    renderer.render(scene, camera);
    renderer.setViewport(half, 0, w - half, h);
    renderer.setScissor(half, 0, w - half, h);
    renderer.render(scene2, camera);
  });
  window.shbakeReady = true;
}

main().catch((e) => {
  status.textContent = `error: ${e.message}`;
  window.shbakeError = String(e.stack || e);
  console.error(e);
});
