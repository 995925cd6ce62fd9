// orbitscan model viewer: draws model/mesh.glb (vertex-coloured glTF binary) and the camera ring
// with plain WebGL, offline. Drag to orbit, wheel to zoom, double-click to reset.
// The canvas carries data-glb (URL of the .glb) and data-cameras (JSON [[x, y, z], ...], glTF
// frame, y up). Over http(s) the .glb is fetched; from a file:// page (where browsers refuse
// fetch) the same bytes come from model/mesh_glb.js (window.ORBITSCAN_GLB_B64).
// State for tests: canvas.dataset.state = "loading" | "drawn" | "error", dataset.triangles.
(function () {
  "use strict";
  const canvas = document.getElementById("orbitscan-model");
  if (!canvas) return;
  canvas.dataset.state = "loading";

  function fail(msg) {
    canvas.dataset.state = "error";
    canvas.dataset.error = msg;
    const note = document.getElementById("orbitscan-model-note");
    if (note) note.textContent = "3D view unavailable: " + msg;
  }

  function b64bytes(text) {
    const bin = atob(text);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out.buffer;
  }

  async function loadGlb() {
    const url = canvas.dataset.glb;
    if (location.protocol.startsWith("http")) {
      const r = await fetch(url);
      if (!r.ok) throw new Error("fetch " + url + ": HTTP " + r.status);
      return await r.arrayBuffer();
    }
    if (typeof window.ORBITSCAN_GLB_B64 === "string") return b64bytes(window.ORBITSCAN_GLB_B64);
    throw new Error("no model data (model/mesh_glb.js missing)");
  }

  const COMPONENTS = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
  const TYPED = { 5120: Int8Array, 5121: Uint8Array, 5122: Int16Array, 5123: Uint16Array,
    5125: Uint32Array, 5126: Float32Array };

  // glTF binary: a 12-byte header, a JSON chunk, a BIN chunk.
  function parseGlb(buf) {
    const dv = new DataView(buf);
    if (dv.getUint32(0, true) !== 0x46546c67) throw new Error("not a glTF binary");
    let off = 12, json = null, bin = null;
    while (off < dv.byteLength) {
      const len = dv.getUint32(off, true), type = dv.getUint32(off + 4, true);
      if (type === 0x4e4f534a) json = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, off + 8, len)));
      else if (type === 0x004e4942) bin = buf.slice(off + 8, off + 8 + len);
      off += 8 + len;
    }
    if (!json || !bin) throw new Error("glTF binary without JSON or BIN chunk");
    function accessor(i) {
      const a = json.accessors[i], v = json.bufferViews[a.bufferView];
      const T = TYPED[a.componentType], n = COMPONENTS[a.type];
      const start = (v.byteOffset || 0) + (a.byteOffset || 0);
      const stride = v.byteStride || 0;
      if (!stride || stride === n * T.BYTES_PER_ELEMENT) return new T(bin, start, a.count * n);
      const out = new T(a.count * n), src = new T(bin);
      for (let k = 0; k < a.count; k++)
        for (let c = 0; c < n; c++) out[k * n + c] = src[(start + k * stride) / T.BYTES_PER_ELEMENT + c];
      return out;
    }
    const prim = json.meshes[0].primitives[0];
    const pos = accessor(prim.attributes.POSITION);
    let col = null, colN = 4;
    if (prim.attributes.COLOR_0 !== undefined) {
      const a = json.accessors[prim.attributes.COLOR_0];
      colN = COMPONENTS[a.type];
      const raw = accessor(prim.attributes.COLOR_0);
      const scale = a.componentType === 5121 ? 1 / 255 : a.componentType === 5123 ? 1 / 65535 : 1;
      col = new Float32Array(pos.length);
      for (let k = 0; k < pos.length / 3; k++)
        for (let c = 0; c < 3; c++) col[k * 3 + c] = raw[k * colN + c] * scale;
    }
    let idx = prim.indices !== undefined ? accessor(prim.indices) : null;
    if (!idx) { idx = new Uint32Array(pos.length / 3); for (let k = 0; k < idx.length; k++) idx[k] = k; }
    return { pos: pos, col: col, idx: Uint32Array.from(idx) };
  }

  function vertexNormals(pos, idx) {
    const n = new Float32Array(pos.length);
    for (let f = 0; f < idx.length; f += 3) {
      const a = idx[f] * 3, b = idx[f + 1] * 3, c = idx[f + 2] * 3;
      const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
      const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
      const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      for (const p of [a, b, c]) { n[p] += nx; n[p + 1] += ny; n[p + 2] += nz; }
    }
    for (let k = 0; k < n.length; k += 3) {
      const l = Math.hypot(n[k], n[k + 1], n[k + 2]) || 1;
      n[k] /= l; n[k + 1] /= l; n[k + 2] /= l;
    }
    return n;
  }

  function shader(gl, type, src) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }

  function program(gl, vs, fs) {
    const p = gl.createProgram();
    gl.attachShader(p, shader(gl, gl.VERTEX_SHADER, vs));
    gl.attachShader(p, shader(gl, gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    return p;
  }

  const MESH_VS = "attribute vec3 p; attribute vec3 c; attribute vec3 n; uniform mat4 m;" +
    "uniform vec3 eye; varying vec3 vc; void main(){ gl_Position = m * vec4(p, 1.0);" +
    "float l = abs(dot(normalize(n), normalize(eye - p))); vc = c * (0.55 + 0.45 * l); }";
  const MESH_FS = "precision mediump float; varying vec3 vc; void main(){ gl_FragColor = vec4(vc, 1.0); }";
  const CAM_VS = "attribute vec3 p; uniform mat4 m; void main(){ gl_Position = m * vec4(p, 1.0); gl_PointSize = 7.0; }";
  const CAM_FS = "precision mediump float; uniform vec3 k; void main(){ gl_FragColor = vec4(k, 1.0); }";

  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), d = near - far;
    return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / d, -1, 0, 0, 2 * far * near / d, 0];
  }

  function lookAt(eye, at) {
    let zx = eye[0] - at[0], zy = eye[1] - at[1], zz = eye[2] - at[2];
    let l = Math.hypot(zx, zy, zz); zx /= l; zy /= l; zz /= l;
    let xx = zz, xy = 0, xz = -zx;  // up = +y: x = up x z
    l = Math.hypot(xx, xy, xz) || 1; xx /= l; xy /= l; xz /= l;
    const yx = zy * xz - zz * xy, yy = zz * xx - zx * xz, yz = zx * xy - zy * xx;
    return [xx, yx, zx, 0, xy, yy, zy, 0, xz, yz, zz, 0,
      -(xx * eye[0] + xy * eye[1] + xz * eye[2]), -(yx * eye[0] + yy * eye[1] + yz * eye[2]),
      -(zx * eye[0] + zy * eye[1] + zz * eye[2]), 1];
  }

  function mul(a, b) {  // column-major 4x4: a * b
    const o = new Array(16).fill(0);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++)
      for (let k = 0; k < 4; k++) o[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
    return o;
  }

  function buffer(gl, data, target) {
    const b = gl.createBuffer();
    gl.bindBuffer(target || gl.ARRAY_BUFFER, b);
    gl.bufferData(target || gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    return b;
  }

  function attrib(gl, prog, name, buf) {
    const loc = gl.getAttribLocation(prog, name);
    if (loc < 0) return;
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
  }

  function start(model) {
    const gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
    if (!gl) throw new Error("WebGL is not available in this browser");
    if (!gl.getExtension("OES_element_index_uint")) throw new Error("32-bit indices unsupported");
    const cams = new Float32Array(JSON.parse(canvas.dataset.cameras || "[]").flat());
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let k = 0; k < model.pos.length; k++) {
      lo[k % 3] = Math.min(lo[k % 3], model.pos[k]); hi[k % 3] = Math.max(hi[k % 3], model.pos[k]);
    }
    const centre = [0, 1, 2].map((i) => (lo[i] + hi[i]) / 2);
    let size = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
    for (let k = 0; k < cams.length; k += 3)
      size = Math.max(size, 2 * Math.hypot(cams[k] - centre[0], cams[k + 1] - centre[1], cams[k + 2] - centre[2]));
    const home = { az: 0.6, el: 0.35, dist: 1.1 * size };
    const view = Object.assign({}, home);
    const meshProg = program(gl, MESH_VS, MESH_FS), camProg = program(gl, CAM_VS, CAM_FS);
    const colours = model.col || new Float32Array(model.pos.length).fill(0.7);
    const bp = buffer(gl, model.pos), bc = buffer(gl, colours), bn = buffer(gl, vertexNormals(model.pos, model.idx));
    const bi = buffer(gl, model.idx, gl.ELEMENT_ARRAY_BUFFER), bcam = buffer(gl, cams);

    function draw() {
      const w = canvas.clientWidth || canvas.width, h = canvas.clientHeight || canvas.height;
      if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
      gl.viewport(0, 0, canvas.width, canvas.height);
      gl.clearColor(0.93, 0.94, 0.96, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      const eye = [centre[0] + view.dist * Math.cos(view.el) * Math.sin(view.az),
        centre[1] + view.dist * Math.sin(view.el), centre[2] + view.dist * Math.cos(view.el) * Math.cos(view.az)];
      const m = mul(perspective(0.8, canvas.width / canvas.height, size / 100, size * 10), lookAt(eye, centre));
      gl.useProgram(meshProg);
      gl.uniformMatrix4fv(gl.getUniformLocation(meshProg, "m"), false, new Float32Array(m));
      gl.uniform3fv(gl.getUniformLocation(meshProg, "eye"), new Float32Array(eye));
      attrib(gl, meshProg, "p", bp); attrib(gl, meshProg, "c", bc); attrib(gl, meshProg, "n", bn);
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, bi);
      gl.drawElements(gl.TRIANGLES, model.idx.length, gl.UNSIGNED_INT, 0);
      if (cams.length) {
        gl.useProgram(camProg);
        gl.uniformMatrix4fv(gl.getUniformLocation(camProg, "m"), false, new Float32Array(m));
        gl.uniform3fv(gl.getUniformLocation(camProg, "k"), new Float32Array([0.95, 0.45, 0.1]));
        for (let loc = 0; loc < 3; loc++) gl.disableVertexAttribArray(loc);
        attrib(gl, camProg, "p", bcam);
        gl.drawArrays(gl.LINE_LOOP, 0, cams.length / 3);
        gl.drawArrays(gl.POINTS, 0, cams.length / 3);
      }
      canvas.dataset.state = "drawn";
    }

    let drag = null;
    canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener("pointerup", () => { drag = null; });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      view.az -= (e.clientX - drag[0]) * 0.01;
      view.el = Math.max(-1.5, Math.min(1.5, view.el + (e.clientY - drag[1]) * 0.01));
      drag = [e.clientX, e.clientY];
      requestAnimationFrame(draw);
    });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      view.dist = Math.max(size * 0.05, Math.min(size * 5, view.dist * Math.exp(e.deltaY * 0.001)));
      requestAnimationFrame(draw);
    }, { passive: false });
    canvas.addEventListener("dblclick", () => { Object.assign(view, home); requestAnimationFrame(draw); });
    canvas.dataset.triangles = String(model.idx.length / 3);
    draw();
  }

  loadGlb().then(parseGlb).then(start).catch((e) => fail(String(e && e.message || e)));
})();
