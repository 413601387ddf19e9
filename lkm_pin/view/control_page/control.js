// The control page: Meshcat's viewer, a slider per active joint, the readouts.
//
// One websocket (/control/ws) brings the scene (Meshcat's binary commands) and
// the state after every move (text); it carries this page's moves. At most one
// move of this page is in flight: input that arrives meanwhile is sent, as the
// latest slider values, once the answer is back. window.lkm exposes the state
// and, per move, the time from the input event to the first animation frame
// after its scene update (lkm.latencies, ms) for tests and benchmarks.
"use strict";
(function () {
  // A software WebGL (SwiftShader, llvmpipe: headless browsers, machines without a
  // GPU) spends most of a frame on multisampling; there the scene is drawn without it
  // (measured: 300 -> 150 ms a frame on two cores at 1280 x 800) ...
  const software = (() => {
    const gl = document.createElement("canvas").getContext("webgl");
    const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
    const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
    return /swiftshader|llvmpipe|software/i.test(name);
  })();
  if (software) {
    const getContext = HTMLCanvasElement.prototype.getContext;
    HTMLCanvasElement.prototype.getContext = function (type, attributes) {
      if (String(type).startsWith("webgl")) attributes = { ...attributes, antialias: false };
      return getContext.call(this, type, attributes);
    };
  }
  const viewer = new MeshCat.Viewer(document.getElementById("scene"));
  if (software) {
    // ... and on per-pixel (Phong) lighting: per-vertex (Lambert) halves a frame again.
    const handle = viewer.handle_command.bind(viewer);
    viewer.handle_command = (command) => {
      handle(command);
      if (command.type !== "set_object") return;
      viewer.scene.traverse((object) => {
        const m = object.material;
        if (!object.isMesh || !m || !m.isMeshPhongMaterial) return;
        object.material = new MeshCat.THREE.MeshLambertMaterial({
          color: m.color, opacity: m.opacity, transparent: m.transparent, side: m.side,
          vertexColors: m.vertexColors,
        });
        m.dispose();
      });
    };
  }
  const lkm = (window.lkm = {
    viewer, software, ready: false, detached: false, tab: null, state: null, answers: 0,
    latencies: [],
    idle: () => inFlight === null && pending === null,
  });
  const statusLine = document.getElementById("status");
  let socket = null;
  let sliders = [];
  let base = [];          // the active angles of the current state (exact)
  let overrides = {};     // slider index -> value set here, not yet in a state
  let seq = 0;
  let inFlight = null;    // {seq, time, sent}
  let pending = null;     // {time} of the latest input not yet sent
  let dragging = null;    // index of the slider under the pointer

  const fixed = (x, digits) => (x === null || x === undefined ? "n/a" : Number(x).toFixed(digits));
  const sci = (x) => (x === null || x === undefined ? "n/a" : Number(x).toExponential(2));
  const degrees = (x) => (x * 180) / Math.PI;

  function setStatus(text, kind) {
    statusLine.textContent = text;
    statusLine.className = kind;
  }

  function build(state) {
    const box = document.getElementById("sliders");
    box.textContent = "";
    sliders = state.active.map((label, k) => {
      const [low, high] = state.ranges[k];
      const row = document.createElement("div");
      row.className = "joint";
      const name = document.createElement("b");
      name.textContent = label;
      const range = document.createElement("input");
      Object.assign(range, { type: "range", min: low, max: high, step: "0.001", id: `slider-${label}` });
      range.setAttribute("aria-label", `joint ${label} [rad]`);
      const entry = document.createElement("input");
      Object.assign(entry, { type: "number", min: low, max: high, step: "0.001", id: `entry-${label}` });
      entry.setAttribute("aria-label", `joint ${label} [rad], typed`);
      const note = document.createElement("small");
      const limited = Math.abs(low + Math.PI) > 1e-12 || Math.abs(high - Math.PI) > 1e-12;
      note.textContent = `${low.toFixed(3)} to ${high.toFixed(3)} rad` +
        (limited ? " (its limits)" : " (no limits)");
      row.append(name, range, entry, note);
      box.append(row);
      range.addEventListener("pointerdown", () => { dragging = k; });
      range.addEventListener("input", (event) => {
        overrides[k] = Number(range.value);
        entry.value = Number(range.value).toFixed(3);
        request(event.timeStamp);
      });
      entry.addEventListener("change", (event) => {
        const value = Number(entry.value);
        if (entry.validity.badInput || entry.value.trim() === "" || !Number.isFinite(value)) {
          setStatus(`${label}: not a number; type an angle in rad, from ${low.toFixed(3)} ` +
            `to ${high.toFixed(3)}`, "error");
          entry.value = base[k].toFixed(3);
          return;
        }
        const clamped = Math.min(high, Math.max(low, value));
        if (clamped !== value) {
          setStatus(`${label}: ${value} is outside ${low.toFixed(3)} to ${high.toFixed(3)} rad; ` +
            `moving to ${clamped.toFixed(3)}`, "info");
        }
        overrides[k] = clamped;
        range.value = String(clamped);
        entry.value = clamped.toFixed(3);
        request(event.timeStamp);
      });
      return { label, range, entry };
    });
    for (const type of ["pointerup", "pointercancel", "blur"]) {
      window.addEventListener(type, () => { dragging = null; });
    }
    const body = document.querySelector("#angles tbody");
    body.textContent = "";
    state.labels.forEach((label, i) => {
      const row = document.createElement("tr");
      row.id = `angle-${label}`;
      if (state.active_columns.includes(i)) row.className = "active";
      for (const name of ["name", "rad", "deg"]) {
        const cell = document.createElement("td");
        cell.className = name;
        if (name === "name") cell.textContent = label;
        row.append(cell);
      }
      body.append(row);
    });
    for (const name of ["screw", "ellipsoid", "modes"]) {
      document.getElementById(`overlay-${name}`).addEventListener("change", (event) => {
        send({ type: "overlays", seq: ++seq, overlays: { [name]: event.target.checked } });
      });
    }
  }

  function send(message) {
    if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
  }

  function request(time) {
    pending = { time };
    if (inFlight === null) flush();
  }

  function flush() {
    if (pending === null) return;
    const angles = base.map((a, k) => (k in overrides ? overrides[k] : a));
    inFlight = { seq: ++seq, time: pending.time, sent: { ...overrides }, at: performance.now() };
    pending = null;
    send({ type: "move", seq: inFlight.seq, angles });
  }

  function showSliders(all) {
    sliders.forEach((s, k) => {
      if (!all && (k === dragging || k in overrides)) return;
      s.range.value = String(base[k]);
      s.entry.value = base[k].toFixed(3);
    });
  }

  function render(state) {
    state.labels.forEach((label, i) => {
      const row = document.getElementById(`angle-${label}`);
      const q = state.configuration[i];
      row.children[1].textContent = q.toFixed(6);
      row.children[1].dataset.value = String(q);
      row.children[2].textContent = degrees(q).toFixed(2);
    });
    const ee = state.end_effector;
    const unit = state.length_unit_m * 1000;
    document.getElementById("ee-position").textContent =
      `(${ee.position.map((x) => fixed(x, 3)).join(", ")}) units of ${unit} mm, link ${ee.link}`;
    const v = ee.rotation_vector;
    const angle = Math.hypot(...v);
    document.getElementById("ee-rotation").textContent = angle < 1e-12 ? "none (as at home)"
      : `${degrees(angle).toFixed(3)} deg about (${v.map((x) => fixed(x / angle, 4)).join(", ")})`;
    document.getElementById("ee-rpy").textContent =
      ee.rpy.map((x) => `${degrees(x).toFixed(3)}`).join(", ") + " deg";
    document.getElementById("closure").textContent =
      `${sci(state.closure_error)} (|angular| + |linear| / longest stick)`;
    document.getElementById("sigma").textContent =
      `${fixed(state.sigma_min, 4)} (sigma_min / sigma_max ${fixed(state.sigma_ratio, 4)}; ` +
      "moves stop near 1e-4)";
    const c = state.clearance;
    document.getElementById("clearance").textContent = c.distance === null ? "not measured"
      : `${fixed(c.distance, 3)} units between links ${c.links[0]} and ${c.links[1]}`;
    const notes = [];
    for (const name of ["screw", "ellipsoid", "modes"]) {
      document.getElementById(`overlay-${name}`).checked = state.overlays[name];
    }
    if (state.overlays.screw) {
      const s = state.screw;
      notes.push(s === null ? "Screw: move a slider first (the rates are the last move's direction)."
        : `Screw (unit active speed along the last move): pitch ${fixed(s.pitch, 3)} units/rad, ` +
          `amplitude ${fixed(s.amplitude, 4)} rad/s, ${s.kind}.`);
    }
    if (state.overlays.ellipsoid) {
      const e = state.ellipsoid;
      notes.push(`Velocity ellipsoid (unit active rates): semi-axes ${e.radii.map((r) => fixed(r, 2))
        .join(", ")} units/s, drawn as ${e.drawn_over_s} s of motion.`);
    }
    if (state.overlays.modes) {
      const m = state.modes;
      notes.push(`Assembly modes at these actives: ${m.count}` + (m.complete ? "" : " (search incomplete)") +
        (m.current === null ? "" : `; this is mode ${m.current}, the others are ghosts.`));
    }
    document.getElementById("overlay-readouts").textContent = notes.join(" ");
  }

  function onState(message) {
    const state = message.state;
    const first = lkm.state === null;
    const moved = first || state.moves !== lkm.state.moves;  // not an overlay's state
    lkm.state = state;
    lkm.detached = false;
    if (first) build(state);
    base = state.active_angles.slice();
    const mine = inFlight !== null && message.origin === `${lkm.tab}:${inFlight.seq}`;
    if (!moved) {
      render(state);
      return;
    }
    if (state.stopped) {
      overrides = {};
      pending = null;
      showSliders(true);
      setStatus(`Stopped: ${state.stopped.message}. The loop stays at the last safe ` +
        "configuration; the sliders show its angles.", "stopped");
    } else {
      if (mine) {
        for (const [k, value] of Object.entries(inFlight.sent)) {
          if (overrides[k] === value) delete overrides[k];
        }
      } else if (pending === null) {
        overrides = {};
      }
      showSliders(first);
      setStatus(state.moves === 0 ? "Ready: move a slider." : `Moved (move ${state.moves}).`, "ok");
    }
    render(state);
    lkm.ready = true;
  }

  function onAnswer(message) {
    lkm.answers += 1;
    if (inFlight === null || message.seq !== inFlight.seq) {
      if (message.status !== 200) setStatus(message.body.error, "error");
      return;
    }
    const move = inFlight;
    inFlight = null;
    if (message.status !== 200) {
      setStatus(message.body.error, "error");
      overrides = {};  // the loop did not move: the sliders show where it is
      pending = null;
      showSliders(true);
    } else {
      const applied = performance.now();
      requestAnimationFrame(() => {
        const frame = performance.now();
        requestAnimationFrame(() => {
          lkm.latencies.push({
            seq: move.seq, sent: move.at - move.time, first: move.first - move.time,
            applied: applied - move.time,
            frame: frame - move.time,
            next: performance.now() - move.time, stopped: message.body.stopped !== null,
          });
        });
      });
    }
    flush();
  }

  function connect() {
    socket = new WebSocket(`ws://${location.host}/control/ws`);
    socket.binaryType = "arraybuffer";
    socket.onmessage = (event) => {
      if (inFlight !== null && inFlight.first === undefined) inFlight.first = performance.now();
      if (typeof event.data !== "string") {
        const bytes = new Uint8Array(event.data);
        if (bytes[0] !== 0) {
          viewer.handle_command_bytearray(bytes);  // one command (Meshcat's own messages)
          return;
        }
        const view = new DataView(event.data);  // 0, then (uint32 length, command) ...
        for (let at = 1; at < bytes.length;) {
          const length = view.getUint32(at, true);
          viewer.handle_command_bytearray(bytes.subarray(at + 4, at + 4 + length));
          at += 4 + length;
        }
        return;
      }
      const message = JSON.parse(event.data);
      if (message.type === "hello") lkm.tab = message.tab;
      else if (message.type === "state") onState(message);
      else if (message.type === "answer") onAnswer(message);
      else if (message.type === "detached") {
        lkm.detached = true;
        setStatus("No controller: the viewer's control page was stopped (Viewer.control() " +
          "starts it); the scene no longer follows the sliders.", "error");
      } else if (message.type === "error") setStatus(message.error, "error");
    };
    socket.onclose = () => {
      setStatus("Disconnected: the server stopped. Reload the page once it runs again.", "error");
    };
  }

  connect();
})();
