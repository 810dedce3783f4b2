// Grasp drawer: a 3-D replay of the hand's links, the object and the table with three.js (vendored by the web UI).
// World frame z-up, metres. Frames: times (f,), bodies (hand links, then "object"), poses (f, n, 7) = position and
// quaternion (w, x, y, z); meshes are glTF files in each body's own frame (the table in the world frame).
// All panels share one camera: orbiting or zooming in one moves the others too.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

const loader = new GLTFLoader();
const meshes = new Map(); // asset name -> Promise<Object3D>
const states = new Map(); // canvas -> per-panel state
const camera = new THREE.PerspectiveCamera(35, 1.6, 0.01, 10);
camera.up.set(0, 0, 1);
const target = new THREE.Vector3();
let framedFor = null; // the question whose object the camera was last aimed at
let hideModels = false;
const stats = {}; // panel index -> what was drawn (read by tests)

const MATERIALS = {
  hand: new THREE.MeshStandardMaterial({ color: 0x8a94a6, roughness: 0.55, metalness: 0.1 }),
  object: new THREE.MeshStandardMaterial({ color: 0xe07a2f, roughness: 0.6 }),
  table: new THREE.MeshStandardMaterial({ color: 0xd9c7a7, roughness: 0.9 }),
};

function mesh(name, url, material) {
  if (!meshes.has(name)) {
    meshes.set(name, loader.loadAsync(url).then((gltf) => {
      gltf.scene.traverse((o) => { if (o.isMesh) { o.material = material; } });
      return gltf.scene;
    }));
  }
  return meshes.get(name);
}

function label(text) {
  const c = document.createElement("canvas");
  c.width = 512; c.height = 64;
  const g = c.getContext("2d");
  g.font = "bold 34px system-ui, sans-serif"; g.fillStyle = "#1d6a3a"; g.fillText(text, 6, 44);
  const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: new THREE.CanvasTexture(c), depthTest: false }));
  sprite.center.set(0, 0.5);
  sprite.scale.set(0.2, 0.025, 1);
  return sprite;
}

function liftMarker(frames, scene) {
  const [x, y] = frames.object_start, z0 = frames.object_start[2], z1 = frames.lift_target_z;
  const group = new THREE.Group();
  const ring = new THREE.Mesh(new THREE.RingGeometry(0.055, 0.06, 48),
    new THREE.MeshBasicMaterial({ color: 0x1f8a4c, side: THREE.DoubleSide, transparent: true, opacity: 0.8 }));
  ring.position.set(x, y, z1);
  const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(x + 0.06, y, z0),
    new THREE.Vector3(x + 0.06, y, z1)]), new THREE.LineDashedMaterial({ color: 0x1f8a4c, dashSize: 0.01, gapSize: 0.006 }));
  line.computeLineDistances();
  const tag = label(`lift target +${Math.round(scene.lift_height * 100)} cm`);
  tag.position.set(x + 0.07, y, z1 + 0.02);
  group.add(ring, line, tag);
  return group;
}

function panel(canvas, view) {
  let st = states.get(canvas);
  if (st && st.question === view.questionId) return st;
  if (st) st.controls.dispose();
  const renderer = st ? st.renderer : new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xe8f1fb);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.8);
  sun.position.set(0.6, -0.8, 1.4);
  scene.add(sun);
  const controls = new OrbitControls(camera, canvas);
  controls.target = target; // one target object for all panels: they orbit together
  controls.enableDamping = false;
  controls.addEventListener("change", () => view.redraw());
  const bodies = view.frames.bodies.map(() => null);
  st = { renderer, scene, controls, bodies, question: view.questionId, loaded: 0, needed: bodies.length + 1 };
  states.set(canvas, st);
  const f = view.frames;
  const add = (promise, i) => promise.then((obj) => {
    if (states.get(canvas) !== st) return;
    const copy = obj.clone();
    if (i === null) scene.add(copy); else { bodies[i] = copy; scene.add(copy); }
    st.loaded += 1;
    view.redraw();
  }).catch((err) => { document.body.dataset.drawError = "mesh: " + err.message; });
  add(mesh("table", view.assetUrl("table"), MATERIALS.table), null);
  f.bodies.forEach((name, i) => {
    const asset = name === "object" ? f.object : "link-" + name;
    add(mesh(asset, view.assetUrl(asset), name === "object" ? MATERIALS.object : MATERIALS.hand), i);
  });
  scene.add(liftMarker(f, view.scene));
  if (framedFor !== view.questionId) { // aim at the object, from the front-left, when a new question comes
    framedFor = view.questionId;
    const [x, y, z] = f.object_start;
    target.set(x, y, z + 0.15);
    camera.position.set(x - 0.4, y - 0.52, z + 0.38);
  }
  controls.update(); // the constructor aimed the camera at its own default target; aim it at the shared one
  return st;
}

const pos = new THREE.Vector3(), q0 = new THREE.Quaternion(), q1 = new THREE.Quaternion();

function pose(frames, i, j, a, out) {
  const p = frames.poses[i][j], r = frames.poses[Math.min(i + 1, frames.poses.length - 1)][j];
  pos.set(p[0] + a * (r[0] - p[0]), p[1] + a * (r[1] - p[1]), p[2] + a * (r[2] - p[2]));
  q0.set(p[4], p[5], p[6], p[3]);
  q1.set(r[4], r[5], r[6], r[3]);
  out.position.copy(pos);
  out.quaternion.slerpQuaternions(q0, q1, a);
}

PrefGrasp.registerDrawer("grasping", {
  kind: "webgl",
  debug: {
    hideModels(on) { hideModels = Boolean(on); },
    stats() { return stats; },
  },
  release(canvas) {
    const st = states.get(canvas);
    if (st) { st.controls.dispose(); st.renderer.dispose(); states.delete(canvas); }
  },
  draw(canvas, view) {
    const st = panel(canvas, view);
    const f = view.frames, times = f.times;
    let i = 0;
    while (i + 1 < times.length && times[i + 1] <= view.t) i++;
    const span = i + 1 < times.length ? times[i + 1] - times[i] : 0;
    const a = span > 0 ? Math.min(Math.max((view.t - times[i]) / span, 0), 1) : 0;
    st.bodies.forEach((obj, j) => {
      if (!obj) return;
      pose(f, i, j, a, obj);
      obj.visible = !hideModels;
    });
    const dpr = window.devicePixelRatio || 1;
    st.renderer.setPixelRatio(dpr);
    st.renderer.setSize(view.width, view.height, false);
    camera.aspect = view.width / Math.max(view.height, 1);
    camera.updateProjectionMatrix();
    st.renderer.render(st.scene, camera);
    stats[view.index] = { triangles: st.renderer.info.render.triangles, loaded: st.loaded, needed: st.needed,
                          frame: i, hidden: hideModels };
  },
});
