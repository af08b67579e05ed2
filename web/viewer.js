// semfuse operator viewer. Polls the server with sequence numbers: /api/summary (small JSON),
// /api/map?since=SEQ (only the map blocks changed since the last poll, binary), /api/scan
// (binary), /api/image/K (JPEG/PNG of camera K, fetched only when its sequence number moved).
// The binary layouts are documented in docs/viewer.md. Exposes the drawn state as
// window.semfuseViewer and as JSON in #semfuse-state (for tests and scripts).
'use strict';
(function () {
  const POLL_MS = 200;          // a 10 Hz cloud is drawn at least every other scan
  const REBUILD_MS = 250;       // the map geometry is rebuilt at most this often
  const SCAN_COLOUR_LIGHTEN = 0.35;
  const token = new URLSearchParams(location.search).get('token');
  const api = (path) => token ? path + (path.includes('?') ? '&' : '?') + 'token=' +
      encodeURIComponent(token) : path;

  const view = {
    classes: [], enabled: [], blocks: new Map(), mapSeq: 0, voxelSize: 0.25,
    dirty: false, lastRebuild: 0, drawnCounts: [], drawnTotal: 0, colourMode: 'class',
    scanSeq: -1, scanPoints: 0, cameraSeq: new Map(), imagesLoaded: new Map(), summary: null,
    userMoved: false, polls: 0, errors: 0,
  };

  // ------------------------------------------------------------------ three.js scene
  const container = document.getElementById('map');
  const status = document.getElementById('status');
  if (typeof THREE === 'undefined') {
    status.textContent = 'three.js is missing on the server (Debian package libjs-three)';
    status.classList.add('error');
  }
  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setClearColor(0x181818);
  container.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(55, 1, 0.1, 5000);
  camera.up.set(0, 0, 1);  // the map's frame W is z-up
  camera.position.set(-30, -30, 30);
  const controls = THREE.OrbitControls ? new THREE.OrbitControls(camera, renderer.domElement) : null;
  if (controls) controls.addEventListener('start', () => { view.userMoved = true; });
  const mapGeometry = new THREE.BufferGeometry();
  const mapMaterial = new THREE.PointsMaterial({ size: 0.3, vertexColors: THREE.VertexColors });
  const mapPoints = new THREE.Points(mapGeometry, mapMaterial);
  mapPoints.frustumCulled = false;
  scene.add(mapPoints);
  const scanGeometry = new THREE.BufferGeometry();
  const scanPoints = new THREE.Points(scanGeometry,
      new THREE.PointsMaterial({ size: 2, sizeAttenuation: false, vertexColors: THREE.VertexColors }));
  scanPoints.frustumCulled = false;
  scene.add(scanPoints);
  const trajectoryGeometry = new THREE.BufferGeometry();
  const trajectory = new THREE.Line(trajectoryGeometry, new THREE.LineBasicMaterial({ color: 0xffff00 }));
  trajectory.frustumCulled = false;
  scene.add(trajectory);
  const platform = new THREE.Mesh(new THREE.SphereGeometry(0.8, 12, 8),
      new THREE.MeshBasicMaterial({ color: 0xffff00 }));
  platform.visible = false;
  scene.add(platform);

  function resize() {
    const w = container.clientWidth || 400, h = container.clientHeight || 300;
    renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  }
  window.addEventListener('resize', resize);
  resize();

  // ------------------------------------------------------------------ colours
  const ramp = (t) => {  // dark blue → green → yellow, readable on the dark background
    t = Math.min(1, Math.max(0, t));
    return [Math.min(1, 2 * t) * 0.95, 0.2 + 0.75 * t, 0.55 * (1 - t) + 0.1];
  };
  function voxelColour(label, conf, ent) {
    if (view.colourMode === 'confidence') return ramp(conf / 255);
    if (view.colourMode === 'entropy') return ramp(1 - ent / 255);  // certain = bright
    const c = view.classes[label] ? view.classes[label].color : [255, 255, 255];
    return [c[0] / 255, c[1] / 255, c[2] / 255];
  }

  // ------------------------------------------------------------------ map blocks
  function readMapDelta(buffer) {
    const dv = new DataView(buffer);
    const magic = String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3));
    if (magic !== 'SFVM' || dv.getUint32(4, true) !== 1) throw new Error('unknown map message');
    const seq = dv.getUint32(8, true), blocks = dv.getUint32(12, true);
    view.voxelSize = dv.getFloat32(16, true);
    let off = 24;
    for (let b = 0; b < blocks; ++b) {
      const key = dv.getInt32(off, true) + ',' + dv.getInt32(off + 4, true) + ',' + dv.getInt32(off + 8, true);
      const n = dv.getUint32(off + 12, true);
      off += 16;
      if (n === 0) { view.blocks.delete(key); continue; }
      const block = { xyz: new Float32Array(3 * n), label: new Uint8Array(n), conf: new Uint8Array(n),
                      ent: new Uint8Array(n) };
      for (let i = 0; i < n; ++i, off += 16) {
        block.xyz[3 * i] = dv.getFloat32(off, true);
        block.xyz[3 * i + 1] = dv.getFloat32(off + 4, true);
        block.xyz[3 * i + 2] = dv.getFloat32(off + 8, true);
        block.label[i] = dv.getUint8(off + 12);
        block.conf[i] = dv.getUint8(off + 13);
        block.ent[i] = dv.getUint8(off + 14);
      }
      view.blocks.set(key, block);
    }
    view.mapSeq = seq;
    view.dirty = true;
  }

  function rebuildMap() {
    let total = 0;
    for (const b of view.blocks.values()) total += b.label.length;
    const pos = new Float32Array(3 * total), col = new Float32Array(3 * total);
    const counts = view.classes.map(() => 0);
    let n = 0;
    for (const b of view.blocks.values()) {
      for (let i = 0; i < b.label.length; ++i) {
        const l = b.label[i];
        if (view.enabled[l] === false) continue;
        counts[l] = (counts[l] || 0) + 1;
        const c = voxelColour(l, b.conf[i], b.ent[i]);
        for (let k = 0; k < 3; ++k) {
          pos[3 * n + k] = b.xyz[3 * i + k];
          col[3 * n + k] = c[k];
        }
        ++n;
      }
    }
    mapGeometry.setAttribute('position', new THREE.BufferAttribute(pos.subarray(0, 3 * n), 3));
    mapGeometry.setAttribute('color', new THREE.BufferAttribute(col.subarray(0, 3 * n), 3));
    mapGeometry.setDrawRange(0, n);
    mapMaterial.size = view.voxelSize * 1.2;
    view.drawnCounts = counts;
    view.drawnTotal = n;
    view.dirty = false;
    view.lastRebuild = performance.now();
    if (!view.userMoved && n > 0) fitCamera(pos.subarray(0, 3 * n));  // follow the growing map
    document.getElementById('voxel-count').textContent = ' · ' + n + ' voxels drawn';
    updateLegend();
    draw();  // also when animation frames are throttled (background tab, headless)
    publish();
  }

  // Looks at the voxels' mean from above and behind (a steep view keeps the near edge from
  // filling the picture), far enough back to see the whole bounding box.
  function fitCamera(pos) {
    const box = new THREE.Box3();
    box.setFromArray(pos);
    const size = box.getSize(new THREE.Vector3());
    const mean = new THREE.Vector3();
    for (let i = 0; i < pos.length; i += 3) mean.x += pos[i], mean.y += pos[i + 1], mean.z += pos[i + 2];
    mean.divideScalar(Math.max(1, pos.length / 3));
    const r = Math.max(size.x, size.y, size.z, 10);
    camera.position.set(mean.x - 0.35 * r, mean.y - 0.8 * r, mean.z + 1.05 * r);
    camera.lookAt(mean);
    if (controls) { controls.target.copy(mean); controls.update(); }
  }

  // ------------------------------------------------------------------ scan, trajectory
  function readScan(buffer) {
    const dv = new DataView(buffer);
    const n = dv.getUint32(12, true);
    const xyz = new Float32Array(buffer.slice(16, 16 + 12 * n));
    const labels = new Uint8Array(buffer, 16 + 12 * n, n);
    const col = new Float32Array(3 * n);
    for (let i = 0; i < n; ++i) {
      const c = view.classes[labels[i]] ? view.classes[labels[i]].color : [255, 255, 255];
      for (let k = 0; k < 3; ++k) col[3 * i + k] = c[k] / 255 * (1 - SCAN_COLOUR_LIGHTEN) + SCAN_COLOUR_LIGHTEN;
    }
    scanGeometry.setAttribute('position', new THREE.BufferAttribute(xyz, 3));
    scanGeometry.setAttribute('color', new THREE.BufferAttribute(col, 3));
    view.scanPoints = n;
  }

  function showTrajectory(points) {
    if (!points.length) return;
    trajectoryGeometry.setAttribute('position',
        new THREE.BufferAttribute(new Float32Array(points.flat()), 3));
    const last = points[points.length - 1];
    platform.position.set(last[0], last[1], last[2]);
    platform.visible = document.getElementById('show-trajectory').checked;
  }

  // ------------------------------------------------------------------ panels
  function setupClasses(classes) {
    view.classes = classes;
    view.enabled = classes.map(() => true);
    const legend = document.getElementById('legend');
    legend.innerHTML = '';
    classes.forEach((c, i) => {
      const label = document.createElement('label');
      label.innerHTML = '<input type="checkbox" checked data-class="' + i + '"><span class="swatch" style="background:rgb(' +
          c.color.join(',') + ')"></span>' + c.name + ' <span class="n"></span>';
      label.querySelector('input').addEventListener('change', (e) => {
        view.enabled[i] = e.target.checked;
        view.dirty = true;
      });
      legend.appendChild(label);
    });
  }

  function updateLegend() {
    document.querySelectorAll('#legend label').forEach((label, i) => {
      label.querySelector('.n').textContent = view.drawnCounts[i] ? '(' + view.drawnCounts[i] + ')' : '';
    });
  }

  function showCameras(cameras) {
    const box = document.getElementById('cameras');
    for (const c of cameras) {
      let fig = document.getElementById('camera-' + c.index);
      if (!fig) {
        fig = document.createElement('figure');
        fig.id = 'camera-' + c.index;
        fig.innerHTML = '<img alt="fused overlay of ' + c.name + '"><figcaption></figcaption>';
        const img = fig.querySelector('img');
        img.addEventListener('load', () => {
          view.imagesLoaded.set(c.name, { width: img.naturalWidth, height: img.naturalHeight, id: img.dataset.id });
          publish();
        });
        box.appendChild(fig);
      }
      if (view.cameraSeq.get(c.index) === c.seq) continue;
      view.cameraSeq.set(c.index, c.seq);
      const img = fig.querySelector('img');
      img.dataset.id = c.id;
      img.src = api('api/image/' + c.index + '?seq=' + c.seq);
      fig.querySelector('figcaption').textContent = c.name + ' · frame ' + c.id;
    }
  }

  const fmt = (v, d) => (typeof v === 'number' && isFinite(v)) ? v.toFixed(d) : '–';
  function showStages(s) {
    const rows = Object.entries(s.stages).map(([name, t]) => '<tr><td>' + name + '</td><td>' + fmt(t.rate_hz, 2) + '</td><td>' +
        fmt(t.latency_ms_median, 1) + '</td><td>' + fmt(t.latency_ms_p95, 1) + '</td><td>' + t.drops +
        '</td><td>' + fmt(t.cpu_percent, 1) + '</td></tr>');
    document.querySelector('#stages tbody').innerHTML = rows.join('');
    const v = s.viewer;
    if (v.scans + v.frames === 0) return;  // a finished run's folder: nothing was streamed
    document.getElementById('viewer-counters').textContent = 'viewer: ' + v.scans + ' scans, ' + v.frames +
        ' frames received; dropped to keep up: ' + v.dropped_frames + ' frames, ' + v.dropped_scans +
        ' scans; images never fetched: ' + v.unseen_images + '; run time ' + fmt(s.wall_s, 1) + ' s';
  }

  const PEOPLE_LISTED = 12;  // the largest groups; the rest are counted
  function showPeople(people) {
    const list = document.getElementById('people');
    if (!people.length) { list.innerHTML = '<li class="none">none yet</li>'; return; }
    const more = people.length > PEOPLE_LISTED ?
        '<li class="none">… and ' + (people.length - PEOPLE_LISTED) + ' smaller groups</li>' : '';
    list.innerHTML = people.slice(0, PEOPLE_LISTED).map((p) => '<li>x ' + fmt(p.position_W[0], 1) + ' m, y ' + fmt(p.position_W[1], 1) +
        ' m, z ' + fmt(p.position_W[2], 1) + ' m — ' + p.voxels + ' voxels, confidence ' +
        fmt(100 * p.confidence, 0) + ' %</li>').join('') + more;
  }

  // ------------------------------------------------------------------ state for tests
  function countsByName() {
    const out = {};
    view.classes.forEach((c, i) => { out[c.name] = view.drawnCounts[i] || 0; });
    return out;
  }
  function snapshot() {
    return {
      source: view.summary ? view.summary.source : '', finished: view.summary ? view.summary.finished : false,
      mapSeq: view.mapSeq, voxels: view.drawnTotal, voxelCountsByClass: countsByName(),
      scanPoints: view.scanPoints, imagesLoaded: Object.fromEntries(view.imagesLoaded),
      people: view.summary ? view.summary.people.length : 0,
      stages: view.summary ? Object.keys(view.summary.stages).length : 0, polls: view.polls, errors: view.errors,
    };
  }
  function publish() {
    document.getElementById('semfuse-state').textContent = JSON.stringify(snapshot());
  }
  window.semfuseViewer = { voxelCountsByClass: countsByName, state: snapshot };

  // ------------------------------------------------------------------ polling
  async function fetchOk(path) {
    const r = await fetch(api(path), { cache: 'no-store' });
    if (!r.ok) throw new Error(path + ': HTTP ' + r.status);
    return r;
  }

  async function poll() {
    const s = await (await fetchOk('api/summary')).json();
    if (!view.summary) {
      setupClasses(s.classes);
      document.getElementById('source').textContent = s.source;
    }
    view.summary = s;
    if (s.map.seq > view.mapSeq) readMapDelta(await (await fetchOk('api/map?since=' + view.mapSeq)).arrayBuffer());
    if (s.scan.seq !== view.scanSeq && s.scan.points > 0) {
      view.scanSeq = s.scan.seq;
      readScan(await (await fetchOk('api/scan')).arrayBuffer());
    }
    if (view.dirty && performance.now() - view.lastRebuild >= REBUILD_MS) rebuildMap();
    showCameras(s.cameras);
    showTrajectory(s.trajectory);
    showStages(s);
    showPeople(s.people);
    status.textContent = s.finished ? 'run finished' : 'running';
    status.classList.remove('error');
    view.polls += 1;
    publish();
  }

  async function loop() {
    try {
      await poll();
    } catch (e) {
      view.errors += 1;
      status.textContent = 'connection: ' + e.message;
      status.classList.add('error');
    }
    setTimeout(loop, POLL_MS);
  }

  function draw() {
    trajectory.visible = document.getElementById('show-trajectory').checked;
    scanPoints.visible = document.getElementById('show-scan').checked;
    if (controls) controls.update();
    renderer.render(scene, camera);
  }
  function frame() {
    if (view.dirty && performance.now() - view.lastRebuild >= REBUILD_MS) rebuildMap();
    draw();
    requestAnimationFrame(frame);
  }

  document.getElementById('colour-mode').addEventListener('change', (e) => {
    view.colourMode = e.target.value;
    view.dirty = true;
  });
  loop();
  requestAnimationFrame(frame);
})();
