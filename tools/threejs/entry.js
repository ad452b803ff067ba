// The parts of three.js the flight view uses, bundled into one file that
// defines the global THREE (see build.mjs). Add a name here when the page
// template (src/ornithopter/viewer/template.html) starts using it.
export {
  AmbientLight, ArrowHelper, BufferAttribute, BufferGeometry, Color, DirectionalLight, DoubleSide,
  Float32BufferAttribute, GridHelper, Group, HemisphereLight, Line, LineBasicMaterial, LineSegments,
  Matrix4, Mesh, MeshBasicMaterial, MeshLambertMaterial, MeshStandardMaterial, Object3D,
  PerspectiveCamera, PlaneGeometry, Quaternion, REVISION, Scene, SphereGeometry, Vector3,
  WebGLRenderer, Fog, EdgesGeometry, AxesHelper,
} from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
