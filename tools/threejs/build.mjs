// Regenerate the bundled three.js of the flight view:
//     cd tools/threejs && npm ci && npm run build
// Writes src/ornithopter/viewer/static/three.bundle.min.js (one IIFE defining
// the global THREE) and three.LICENSE.txt beside it. The versions are pinned
// in package.json / package-lock.json.
import { build } from 'esbuild';
import { readFileSync, writeFileSync, mkdirSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const out = join(here, '..', '..', 'src', 'ornithopter', 'viewer', 'static');
const pkg = JSON.parse(readFileSync(join(here, 'node_modules', 'three', 'package.json'), 'utf8'));
mkdirSync(out, { recursive: true });
await build({
  entryPoints: [join(here, 'entry.js')],
  bundle: true,
  minify: true,
  format: 'iife',
  globalName: 'THREE',
  target: 'es2020',
  legalComments: 'none',
  banner: { js: `/* three.js ${pkg.version} (MIT licence, see three.LICENSE.txt) with OrbitControls; bundled by tools/threejs/build.mjs */` },
  outfile: join(out, 'three.bundle.min.js'),
});
const licence = readFileSync(join(here, 'node_modules', 'three', 'LICENSE'), 'utf8');
writeFileSync(join(out, 'three.LICENSE.txt'),
  `three.js ${pkg.version} (https://threejs.org), bundled in three.bundle.min.js\n\n${licence}`);
console.log(`three.js ${pkg.version} bundled into ${out}`);
