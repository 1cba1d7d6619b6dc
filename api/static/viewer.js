// The trajectory viewer: send a plan request, plot what comes back. No build step, no framework,
// nothing fetched from outside the service (plotly.js is served by it at /assets/plotly.min.js).
//
// Data flow: request text -> POST /v1/plan -> (limits from GET /v1/robots/{name} or the inline
// model, scaled as the request says) -> four time plots, one trace per joint plus one dashed limit
// trace per joint -> POST /v1/fk on at most FK_POINTS samples -> the traced tool path in 3-D beside
// the requested waypoints. Errors (problem+json) are shown in words; a loc of
// ["body", "waypoints", i, ...] marks waypoint i in the 3-D plot.
//
// Process paths (issue 11), each optional so that an older response still draws: the tool point's
// linear speed against time (response `tool_speed`) with the requested limits dashed (each
// segment's requested speed as a step over its time span, `diagnostics.tool_limits.linear_speed`
// as a line), the blended corners circled in the 3-D plot (`diagnostics.blends`), the rotation
// about tool z chosen per waypoint (`waypoint_rotations`, in degrees) and, in words, the segments
// that did not reach their requested speed and the joint that limited them
// (`diagnostics.segment_speeds`). Without `tool_speed` the speed is estimated by finite
// differences of the traced path (FK of a subsample) and said so.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  // plotly's default colour sequence: joint j keeps its colour in every plot.
  const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];
  const MAX_DRAWN = 5000; // samples drawn per trace; longer trajectories are drawn with a stride
  const FK_POINTS = 400; // samples sent to /v1/fk for the traced path
  const TIME_PLOTS = ["plot-positions", "plot-velocities", "plot-accelerations", "plot-jerks"];
  const PROCESS_PLOTS = ["plot-tool-speed", "plot-rotation"];
  const DEG = 180 / Math.PI;
  // A segment "did not reach" its requested speed when the planner says what limited it, or when
  // its top speed stays below the request by more than this share (the planner's own threshold:
  // planner.process.SegmentSpeed sets limited_by below 99 % of the request).
  const SPEED_SHORT = 0.01;
  const PLOT_CONFIG = { responsive: true, displaylogo: false };

  const state = { request: null, response: null, responseText: "", robots: new Map() };

  // ------------------------------------------------------------------------------ HTTP
  function requestId() {
    if (window.crypto && typeof window.crypto.randomUUID === "function") {
      return window.crypto.randomUUID();
    }
    return Array.from({ length: 32 }, () => Math.floor(Math.random() * 16).toString(16)).join("");
  }

  // One call to the service: {ok, status, data, text} or {ok: false, status, problem}.
  async function api(method, path, body) {
    const headers = { Accept: "application/json, application/problem+json",
                      "X-Request-ID": requestId() };
    if (body !== undefined) headers["Content-Type"] = "application/json";
    const token = $("token").value.trim();
    if (token) headers.Authorization = `Bearer ${token}`;
    let resp;
    try {
      resp = await fetch(path, { method, headers,
                                 body: body === undefined ? undefined : JSON.stringify(body) });
    } catch (err) {
      return { ok: false, status: 0, problem: {
        title: "No answer", status: 0, errors: [],
        detail: `The service did not answer (${err.message}).` } };
    }
    const text = await resp.text();
    let data = null;
    try { data = JSON.parse(text); } catch (_) { data = null; }
    if (!resp.ok) {
      const isProblem = data !== null && typeof data === "object" && "detail" in data;
      const problem = isProblem ? data : {
        title: `HTTP ${resp.status}`, status: resp.status, errors: [],
        detail: (text || resp.statusText).slice(0, 500) };
      if (!problem.request_id) problem.request_id = resp.headers.get("x-request-id") || "";
      return { ok: false, status: resp.status, problem };
    }
    return { ok: true, status: resp.status, data, text };
  }

  // ------------------------------------------------------------------------------ status, errors
  function setStatus(kind, message) {
    const el = $("status");
    el.dataset.state = kind;
    el.textContent = message;
  }

  // The request waypoint index an error points at, or null.
  function waypointIndex(loc) {
    if (!Array.isArray(loc)) return null;
    const i = loc.indexOf("waypoints");
    if (i >= 0 && Number.isInteger(loc[i + 1])) return loc[i + 1];
    return null;
  }

  function hideError() {
    $("error").hidden = true;
    $("error-items").replaceChildren();
  }

  // Show a problem document in words; return the failing waypoint index (or null).
  function showError(problem) {
    const status = problem.status ? `${problem.status} ` : "";
    $("error-title").textContent = `${status}${problem.title || "Error"}`;
    $("error-detail").textContent = problem.detail || "";
    const list = $("error-items");
    list.replaceChildren();
    let failing = null;
    for (const item of problem.errors || []) {
      const li = document.createElement("li");
      const where = document.createElement("code");
      where.textContent = Array.isArray(item.loc) ? item.loc.join(" → ") : String(item.loc);
      li.append(where, ` ${item.msg}`);
      if (item.type) {
        const type = document.createElement("span");
        type.className = "small";
        type.textContent = ` (${item.type})`;
        li.append(type);
      }
      const idx = waypointIndex(item.loc);
      if (idx !== null && failing === null) failing = idx;
      list.append(li);
    }
    if (failing !== null) {
      const li = document.createElement("li");
      li.id = "failing-waypoint";
      li.textContent = `Failing waypoint: ${failing} (marked in red in the 3-D plot).`;
      list.prepend(li);
    }
    $("error-request-id").textContent = problem.request_id ? `Request id: ${problem.request_id}` : "";
    $("error").hidden = false;
    return failing;
  }

  // ------------------------------------------------------------------------------ data
  // Column arrays of a plan response, whatever its layout.
  function columns(data) {
    if (data.layout === "points") {
      const p = data.points;
      return { names: data.joint_names, t: p.map((x) => x.time_from_start),
               q: p.map((x) => x.positions), v: p.map((x) => x.velocities),
               a: p.map((x) => x.accelerations) };
    }
    return { names: data.joint_names, t: data.time_from_start, q: data.positions,
             v: data.velocities, a: data.accelerations };
  }

  // Jerk by finite differences of accelerations, at the midpoints of the sample intervals.
  function jerk(t, a) {
    const tj = [];
    const j = [];
    for (let i = 0; i + 1 < t.length; i++) {
      const dt = t[i + 1] - t[i];
      if (!(dt > 0)) continue;
      tj.push(0.5 * (t[i] + t[i + 1]));
      j.push(a[i].map((ai, k) => (a[i + 1][k] - ai) / dt));
    }
    return { t: tj, j };
  }

  // Indices of at most `max` samples out of n, evenly strided, the last one always included.
  function stride(n, max) {
    const step = Math.max(1, Math.ceil(n / max));
    const idx = [];
    for (let i = 0; i < n; i += step) idx.push(i);
    if (n > 0 && idx[idx.length - 1] !== n - 1) idx.push(n - 1);
    return idx;
  }

  // The limits the plan ran under: the robot's, with the request's overrides and scale factors.
  async function effectiveLimits(req) {
    const robot = req.robot === undefined ? "paper-arm" : req.robot;
    let base;
    if (typeof robot === "string") {
      if (!state.robots.has(robot)) {
        const res = await api("GET", `/v1/robots/${encodeURIComponent(robot)}`);
        if (!res.ok) return null;
        state.robots.set(robot, res.data.limits);
      }
      base = state.robots.get(robot);
    } else if (robot && robot.limits) {
      base = robot.limits;
    } else {
      return null;
    }
    const over = req.limits || {};
    const scaled = (key) => {
      const scale = over[`${key}_scale`] === undefined ? 1 : over[`${key}_scale`];
      return (over[key] || base[key]).map((x) => x * scale);
    };
    return { position: base.position, velocity: scaled("velocity"),
             acceleration: scaled("acceleration"), jerk: scaled("jerk") };
  }

  // ------------------------------------------------------------------------------ plots
  function timePlot(id, title, unit, names, t, rows, bounds) {
    const idx = stride(t.length, MAX_DRAWN);
    const x = idx.map((i) => t[i]);
    const traces = names.map((name, k) => ({
      type: "scatter", mode: "lines", name, legendgroup: name,
      x, y: idx.map((i) => rows[i][k]), line: { color: COLORS[k % COLORS.length], width: 1.5 },
    }));
    if (bounds && t.length > 0) {
      const t0 = t[0];
      const t1 = t[t.length - 1];
      names.forEach((name, k) => {
        const [lo, hi] = bounds[k];
        traces.push({
          type: "scatter", mode: "lines", name: `${name} limits`, legendgroup: name,
          showlegend: false, hoverinfo: "name+y", x: [t0, t1, null, t0, t1],
          y: [hi, hi, null, lo, lo],
          line: { color: COLORS[k % COLORS.length], width: 1, dash: "dash" },
        });
      });
    }
    const layout = {
      title: { text: title, font: { size: 14 } }, margin: { l: 60, r: 10, t: 60, b: 40 },
      xaxis: { title: { text: "time [s]" } }, yaxis: { title: { text: unit } },
      legend: { orientation: "h", x: 0, y: 1.0, yanchor: "bottom" },
    };
    $(id).hidden = false;
    return Plotly.react($(id), traces, layout, PLOT_CONFIG);
  }

  async function drawTimePlots(traj, limits) {
    const sym = (v) => (v ? v.map((x) => [-x, x]) : null);
    const jk = jerk(traj.t, traj.a);
    await timePlot("plot-positions", "Joint positions", "rad", traj.names, traj.t, traj.q,
                   limits ? limits.position : null);
    await timePlot("plot-velocities", "Joint velocities", "rad/s", traj.names, traj.t, traj.v,
                   sym(limits && limits.velocity));
    await timePlot("plot-accelerations", "Joint accelerations", "rad/s²", traj.names, traj.t,
                   traj.a, sym(limits && limits.acceleration));
    await timePlot("plot-jerks", "Joint jerk (finite differences of accelerations)", "rad/s³",
                   traj.names, jk.t, jk.j, sym(limits && limits.jerk));
    return stride(traj.t.length, MAX_DRAWN).length < traj.t.length;
  }

  function clearTimePlots() {
    for (const id of [...TIME_PLOTS, ...PROCESS_PLOTS]) {
      Plotly.purge($(id));
      $(id).hidden = true;
    }
    $("process").hidden = true;
  }

  function waypointXYZ(req) {
    const wps = req && Array.isArray(req.waypoints) ? req.waypoints : [];
    const ok = (w) => w && w.position && [w.position.x, w.position.y, w.position.z]
      .every((c) => typeof c === "number");
    const idx = wps.map((w, i) => (ok(w) ? i : -1)).filter((i) => i >= 0);
    return { idx, x: idx.map((i) => wps[i].position.x), y: idx.map((i) => wps[i].position.y),
             z: idx.map((i) => wps[i].position.z) };
  }

  // The tool path the trajectory traces: FK (server side, POST /v1/fk) of a subsample.
  async function tracedPath(req, traj) {
    const idx = stride(traj.q.length, FK_POINTS);
    const robot = req.robot === undefined ? "paper-arm" : req.robot;
    const res = await api("POST", "/v1/fk", { robot, positions: idx.map((i) => traj.q[i]) });
    if (!res.ok) return null;
    const p = res.data.poses.map((pose) => pose.position);
    return { idx, x: p.map((c) => c.x), y: p.map((c) => c.y), z: p.map((c) => c.z) };
  }

  // Axis ranges [[lo, hi] x 3] of equal length holding every point of the traces.
  function cubeRanges(traces) {
    const ranges = ["x", "y", "z"].map((c) => {
      const values = traces.flatMap((t) => t[c]).filter((v) => typeof v === "number");
      return [Math.min(...values), Math.max(...values)];
    });
    const half = 0.55 * Math.max(1e-3, ...ranges.map(([lo, hi]) => hi - lo));
    return ranges.map(([lo, hi]) => [0.5 * (lo + hi) - half, 0.5 * (lo + hi) + half]);
  }

  function drawPath(req, traced, failing, proc) {
    const wp = waypointXYZ(req);
    if (wp.idx.length === 0 && !traced) {
      Plotly.purge($("plot-path"));
      return Promise.resolve();
    }
    const traces = [{
      type: "scatter3d", mode: "lines+markers", name: "requested waypoints",
      x: wp.x, y: wp.y, z: wp.z, text: wp.idx.map((i) => `waypoint ${i}`),
      hovertemplate: "%{text}<br>x %{x:.4f} m<br>y %{y:.4f} m<br>z %{z:.4f} m<extra></extra>",
      marker: { size: 3, color: "#5b6475" }, line: { color: "#9aa3b2", width: 2 },
    }];
    if (traced) {
      traces.push({
        type: "scatter3d", mode: "lines", name: "traced path (FK of the samples)",
        x: traced.x, y: traced.y, z: traced.z, line: { color: "#1f77b4", width: 5 },
      });
    }
    const corners = proc ? blendedCorners(proc).filter((b) => wp.idx.includes(b.waypoint)) : [];
    if (corners.length > 0) {
      const at = (b) => wp.idx.indexOf(b.waypoint);
      traces.push({
        type: "scatter3d", mode: "markers", name: "blended waypoints",
        x: corners.map((b) => wp.x[at(b)]), y: corners.map((b) => wp.y[at(b)]),
        z: corners.map((b) => wp.z[at(b)]),
        text: corners.map((b) => `waypoint ${b.waypoint} blended, radius ${mm(b.radius)} mm, ` +
                                 `deviation ${mm(b.deviation)} mm`),
        hovertemplate: "%{text}<extra></extra>",
        marker: { size: 6, color: "#ff7f0e", symbol: "circle-open", line: { width: 2 } },
      });
      const wps = requestWaypoints(req);
      const ring = { x: [], y: [], z: [] };
      for (const b of corners) {
        const c = cornerCircle(wps, b.waypoint, b.radius);
        for (const key of ["x", "y", "z"]) ring[key].push(...c[key], null);
      }
      traces.push({
        type: "scatter3d", mode: "lines", name: "blend radii", hoverinfo: "skip",
        x: ring.x, y: ring.y, z: ring.z, line: { color: "#ff7f0e", width: 2 },
      });
    }
    const k = failing === null ? -1 : wp.idx.indexOf(failing);
    if (k >= 0) {
      traces.push({
        type: "scatter3d", mode: "markers+text", name: `failing waypoint ${failing}`,
        x: [wp.x[k]], y: [wp.y[k]], z: [wp.z[k]], text: [`waypoint ${failing}`],
        textposition: "top center",
        marker: { size: 8, color: "#b3261e", symbol: "diamond" },
      });
    }
    const r = cubeRanges(traces);
    const axis = (name, range) => ({ title: { text: `${name} [m]` }, range });
    const layout = {
      title: { text: "Tool path (world frame)", font: { size: 14 } },
      margin: { l: 0, r: 0, t: 40, b: 0 }, legend: { orientation: "h" },
      // One scale on every axis (a flat path would otherwise be stretched along its thin axis).
      scene: { aspectmode: "cube", xaxis: axis("x", r[0]), yaxis: axis("y", r[1]),
               zaxis: axis("z", r[2]) },
    };
    return Plotly.react($("plot-path"), traces, layout, PLOT_CONFIG);
  }

  // ------------------------------------------------------------------------------ process paths
  const isNum = (x) => typeof x === "number" && Number.isFinite(x);
  // An array of numbers, or [] for anything else (absent, null, mistyped: an older response).
  const numbers = (x) => (Array.isArray(x) && x.every(isNum) ? x : []);
  const objects = (x) => (Array.isArray(x) ? x.filter((v) => v && typeof v === "object") : []);
  const asObject = (x) => (x && typeof x === "object" && !Array.isArray(x) ? x : {});

  // The process fields of a plan response, normalised; every one may be absent.
  function processOf(data, req) {
    const d = asObject(data.diagnostics);
    const n = columns(data).t.length;
    const speed = numbers(data.tool_speed);
    const reported = asObject(d.tool_limits);
    const requested = asObject(asObject(req).tool_limits);
    const linear = isNum(reported.linear_speed) ? reported.linear_speed
      : (isNum(requested.linear_speed) ? requested.linear_speed : null);
    return {
      toolSpeed: speed.length === n ? speed : [],
      rotations: numbers(data.waypoint_rotations),
      deviations: numbers(data.blend_deviations),
      segments: objects(d.segment_speeds).filter((s) => Number.isInteger(s.segment)),
      blends: objects(d.blends).filter((b) => Number.isInteger(b.waypoint)),
      times: numbers(data.waypoint_times),
      linearLimit: linear,
    };
  }

  function requestWaypoints(req) {
    return req && Array.isArray(req.waypoints) ? req.waypoints : [];
  }

  // The requested speed of each segment [m/s] (null: none): the diagnostics' when reported,
  // else as the planner defines it from the request: the waypoint's `speed` (segment i starts
  // at waypoint i) or the tool's linear speed limit, the smaller.
  function requestedSpeeds(proc, req, m) {
    const out = new Array(Math.max(0, m - 1)).fill(null);
    if (proc.segments.length > 0) {
      for (const s of proc.segments) {
        if (s.segment >= 0 && s.segment < out.length && isNum(s.requested)) {
          out[s.segment] = s.requested;
        }
      }
      return out;
    }
    const cap = proc.linearLimit;
    requestWaypoints(req).forEach((w, i) => {
      if (i >= out.length) return;
      const own = w && isNum(w.speed) ? w.speed : null;
      out[i] = own === null ? cap : (cap === null ? own : Math.min(own, cap));
    });
    return out;
  }

  // A step over the segments' time spans: {x, y} with null between segments, or null if empty.
  function segmentStep(values, times) {
    const x = [];
    const y = [];
    values.forEach((v, i) => {
      if (v === null || !isNum(times[i]) || !isNum(times[i + 1])) return;
      x.push(times[i], times[i + 1], null);
      y.push(v, v, null);
    });
    return x.length > 0 ? { x, y } : null;
  }

  // Tool speed by finite differences of the traced path, at the midpoints of its intervals.
  function fkSpeed(traced, t) {
    const out = { t: [], v: [] };
    if (!traced) return out;
    for (let k = 0; k + 1 < traced.idx.length; k++) {
      const dt = t[traced.idx[k + 1]] - t[traced.idx[k]];
      if (!(dt > 0)) continue;
      const d = Math.hypot(traced.x[k + 1] - traced.x[k], traced.y[k + 1] - traced.y[k],
                           traced.z[k + 1] - traced.z[k]);
      out.t.push(0.5 * (t[traced.idx[k]] + t[traced.idx[k + 1]]));
      out.v.push(d / dt);
    }
    return out;
  }

  // The tool speed plot; returns a note for the summary, or "" when nothing needs saying.
  async function drawToolSpeed(proc, req, t, traced) {
    const el = $("plot-tool-speed");
    const traces = [];
    let note = "";
    if (proc.toolSpeed.length > 0) {
      const idx = stride(t.length, MAX_DRAWN);
      traces.push({ type: "scatter", mode: "lines", name: "tool speed",
                    x: idx.map((i) => t[i]), y: idx.map((i) => proc.toolSpeed[i]),
                    line: { color: "#1f77b4", width: 1.5 } });
    } else {
      const est = fkSpeed(traced, t);
      if (est.t.length === 0) {
        Plotly.purge(el);
        el.hidden = true;
        return "No tool speed in the response and no traced path: no tool speed plot.";
      }
      traces.push({ type: "scatter", mode: "lines", name: "tool speed (finite differences of FK)",
                    x: est.t, y: est.v, line: { color: "#1f77b4", width: 1.5 } });
      note = "The response has no tool speed: the plot shows finite differences of the traced path.";
    }
    const m = proc.times.length;
    const step = segmentStep(requestedSpeeds(proc, req, m), proc.times);
    if (step) {
      traces.push({ type: "scatter", mode: "lines", name: "requested segment speed",
                    x: step.x, y: step.y, hoverinfo: "name+y",
                    line: { color: "#d62728", width: 1.5, dash: "dash" } });
    }
    const reached = new Array(Math.max(0, m - 1)).fill(null);
    for (const s of proc.segments) {
      if (s.segment >= 0 && s.segment < reached.length && isNum(s.reached)) {
        reached[s.segment] = s.reached;
      }
    }
    const rstep = segmentStep(reached, proc.times);
    if (rstep) {
      traces.push({ type: "scatter", mode: "lines", name: "reached segment speed",
                    x: rstep.x, y: rstep.y, hoverinfo: "name+y", visible: "legendonly",
                    line: { color: "#2ca02c", width: 1, dash: "dot" } });
    }
    if (proc.linearLimit !== null && t.length > 0) {
      traces.push({ type: "scatter", mode: "lines", name: "tool speed limit",
                    x: [t[0], t[t.length - 1]], y: [proc.linearLimit, proc.linearLimit],
                    hoverinfo: "name+y", line: { color: "#9467bd", width: 1.5, dash: "dash" } });
    }
    const layout = {
      title: { text: "Tool point linear speed", font: { size: 14 } },
      margin: { l: 60, r: 10, t: 90, b: 40 }, // room for a legend of two rows
      xaxis: { title: { text: "time [s]" } }, yaxis: { title: { text: "m/s" }, rangemode: "tozero" },
      legend: { orientation: "h", x: 0, y: 1.0, yanchor: "bottom" },
    };
    el.hidden = false;
    await Plotly.react(el, traces, layout, PLOT_CONFIG);
    return note;
  }

  async function drawRotation(proc) {
    const el = $("plot-rotation");
    const m = Math.min(proc.rotations.length, proc.times.length);
    if (m === 0) {
      Plotly.purge(el);
      el.hidden = true;
      return;
    }
    const traces = [{
      type: "scatter", mode: "lines+markers", name: "rotation about tool z",
      x: proc.times.slice(0, m), y: proc.rotations.slice(0, m).map((r) => r * DEG),
      text: proc.rotations.slice(0, m).map((_, i) => `waypoint ${i}`),
      hovertemplate: "%{text}<br>t %{x:.3f} s<br>%{y:.2f}°<extra></extra>",
      marker: { size: 4, color: "#ff7f0e" }, line: { color: "#ff7f0e", width: 1.5 },
    }];
    const layout = {
      title: { text: "Rotation about the tool z axis at each waypoint", font: { size: 14 } },
      margin: { l: 60, r: 10, t: 60, b: 40 },
      xaxis: { title: { text: "time [s]" } }, yaxis: { title: { text: "°" } },
      showlegend: false,
    };
    el.hidden = false;
    await Plotly.react(el, traces, layout, PLOT_CONFIG);
  }

  // The blended waypoints: [{waypoint, radius, requested, deviation}] with radius > 0.
  function blendedCorners(proc) {
    return proc.blends.filter((b) => isNum(b.radius) && b.radius > 0);
  }

  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                           a[0] * b[1] - a[1] * b[0]];
  const unit = (a) => {
    const n = Math.hypot(...a);
    return n > 1e-12 ? a.map((c) => c / n) : null;
  };

  // A circle of radius r about waypoint k, in the plane of its two segments (any plane holding
  // the incoming segment when they are parallel): {x, y, z} arrays.
  function cornerCircle(wps, k, r) {
    const p = (w) => (w && w.position ? [w.position.x, w.position.y, w.position.z] : null);
    const c = p(wps[k]);
    const a = p(wps[k - 1]);
    const b = p(wps[k + 1]);
    let u = a ? unit(sub(a, c)) : null;
    const w = b ? unit(sub(b, c)) : null;
    if (!u) u = w || [1, 0, 0];
    let normal = w ? unit(cross(u, w)) : null;
    if (!normal) {
      const axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
      const e = axes.reduce((best, ax) => (Math.abs(ax[0] * u[0] + ax[1] * u[1] + ax[2] * u[2]) <
        Math.abs(best[0] * u[0] + best[1] * u[1] + best[2] * u[2]) ? ax : best));
      normal = unit(cross(u, e));
    }
    const v = cross(normal, u);
    const out = { x: [], y: [], z: [] };
    for (let j = 0; j <= 48; j++) {
      const th = (2 * Math.PI * j) / 48;
      const cs = Math.cos(th);
      const sn = Math.sin(th);
      out.x.push(c[0] + r * (cs * u[0] + sn * v[0]));
      out.y.push(c[1] + r * (cs * u[1] + sn * v[1]));
      out.z.push(c[2] + r * (cs * u[2] + sn * v[2]));
    }
    return out;
  }

  function toleranceOf(req, i) {
    const w = requestWaypoints(req)[i];
    const own = w && w.orientation_tolerance ? w.orientation_tolerance.about_tool_z : undefined;
    if (isNum(own)) return own;
    const top = asObject(asObject(req).orientation_tolerance).about_tool_z;
    return isNum(top) ? top : 0;
  }

  function mm(x) {
    return isNum(x) ? (1e3 * x).toFixed(3) : "–";
  }

  // A list item per segment that did not reach its requested speed, in words.
  function showSegmentSpeeds(proc, names) {
    const box = $("segment-speeds");
    box.replaceChildren();
    const h = document.createElement("h2");
    h.textContent = "Segment speeds";
    box.append(h);
    const withSpeed = proc.segments.filter((s) => isNum(s.requested));
    const short = withSpeed.filter((s) => s.limited_by ||
      (isNum(s.reached) && s.reached < s.requested * (1 - SPEED_SHORT)));
    const p = document.createElement("p");
    p.id = "segment-speeds-summary";
    if (proc.segments.length === 0) {
      p.textContent = "The response reports no segment speeds.";
    } else if (withSpeed.length === 0) {
      p.textContent = "No segment has a requested speed.";
    } else if (short.length === 0) {
      p.textContent = `Every segment with a requested speed reached it (${withSpeed.length}).`;
    } else {
      p.textContent = `${short.length} of ${withSpeed.length} segments with a requested speed ` +
                      "did not reach it:";
    }
    box.append(p);
    if (short.length === 0) return;
    const ul = document.createElement("ul");
    for (const s of short) {
      const li = document.createElement("li");
      li.className = "short";
      li.dataset.segment = String(s.segment);
      const j = Number.isInteger(s.joint) ? s.joint : null;
      // joint is an index into joint_names (0-based): say the name a person reads elsewhere.
      const joint = j === null ? null : (names[j] ? names[j] : `joint index ${j}`);
      const what = typeof s.limited_by === "string" ? s.limited_by.replace(/_/g, " ") : null;
      let by;
      if (joint !== null) by = `limited by the ${what || ""}${what ? " " : ""}limit of ${joint}`;
      else if (s.limited_by === "blend") by = "the segment is all blend zone";
      else if (what) by = `limited by the tool's ${what} limit`;
      else by = "what limited it is not reported";
      li.textContent = `Segment ${s.segment} (waypoint ${s.segment} → ${s.segment + 1}): ` +
                       `requested ${(1e3 * s.requested).toFixed(1)} mm/s, reached ` +
                       `${isNum(s.reached) ? (1e3 * s.reached).toFixed(1) : "–"} mm/s; ${by}.`;
      ul.append(li);
    }
    box.append(ul);
  }

  function showRollTable(proc, req, m) {
    const body = $("roll-table").tBodies[0];
    body.replaceChildren();
    const blends = new Map(proc.blends.map((b) => [b.waypoint, b]));
    for (let i = 0; i < m; i++) {
      const tr = document.createElement("tr");
      const b = blends.get(i);
      const w = requestWaypoints(req)[i];
      const asked = b && isNum(b.requested) ? b.requested
        : (w && isNum(w.blend_radius) ? w.blend_radius : asObject(req).blend_radius);
      let radius = b && isNum(b.radius) ? mm(b.radius) : "–";
      if (b && isNum(b.radius) && isNum(asked) && Math.abs(asked - b.radius) > 1e-12) {
        radius += ` (requested ${mm(asked)})`;
      }
      const deviation = isNum(proc.deviations[i]) ? proc.deviations[i]
        : (b ? b.deviation : undefined);
      const tol = toleranceOf(req, i);
      const cells = [
        String(i), fmt(proc.times[i]),
        isNum(proc.rotations[i]) ? (proc.rotations[i] * DEG).toFixed(2) : "–",
        tol >= Math.PI - 1e-9 ? "free" : (tol * DEG).toFixed(1), radius, mm(deviation),
      ];
      cells.forEach((text, k) => {
        const cell = document.createElement(k === 0 ? "th" : "td");
        cell.textContent = text;
        tr.append(cell);
      });
      body.append(tr);
    }
  }

  // The process section; hidden (with a note) when the response has none of its fields.
  function showProcess(data, req, proc) {
    const any = proc.toolSpeed.length + proc.rotations.length + proc.deviations.length +
                proc.segments.length + proc.blends.length > 0;
    if (!any) {
      $("process").hidden = true;
      return "The response has no tool speed, blend or rotation fields (an older service).";
    }
    showSegmentSpeeds(proc, Array.isArray(data.joint_names) ? data.joint_names : []);
    showRollTable(proc, req, proc.times.length);
    const n = blendedCorners(proc).length;
    $("process-note").textContent = `${n} blended waypoint${n === 1 ? "" : "s"} ` +
      "(circled in orange in the 3-D plot, with the radius used).";
    $("process").hidden = false;
    return "";
  }

  // ------------------------------------------------------------------------------ summary
  function fmt(x, digits = 3) {
    return typeof x === "number" ? x.toFixed(digits) : "–";
  }

  function showSummary(data, notes) {
    const d = data.diagnostics;
    const numbers = [
      ["Duration", `${fmt(d.duration)} s`],
      ["Time-optimal duration", `${fmt(d.time_optimal_duration)} s`],
      ["Ratio to time-optimal", fmt(d.duration_ratio)],
      ["Samples", String(columns(data).t.length)],
      ["Waypoints", String(data.waypoint_times.length)],
      ["Cartesian path samples", String(d.path_samples)],
      ["Largest tool deviation", `${fmt(d.max_deviation_position * 1e3)} mm, ` +
                                 `${fmt(d.max_deviation_rotation * 1e3)} mrad`],
    ];
    const dl = $("summary-numbers");
    dl.replaceChildren();
    for (const [k, v] of numbers) {
      const dt = document.createElement("dt");
      dt.textContent = k;
      const dd = document.createElement("dd");
      dd.textContent = v;
      dl.append(dt, dd);
    }
    const u = d.utilisation;
    const head = document.createElement("tr");
    for (const h of ["Joint", "velocity", "acceleration", "jerk"]) {
      const th = document.createElement("th");
      th.textContent = h;
      head.append(th);
    }
    $("utilisation").tHead.replaceChildren(head);
    const body = $("utilisation").tBodies[0];
    body.replaceChildren();
    data.joint_names.forEach((name, k) => {
      const tr = document.createElement("tr");
      const th = document.createElement("th");
      th.textContent = name;
      tr.append(th);
      for (const key of ["velocity", "acceleration", "jerk"]) {
        const td = document.createElement("td");
        const value = u[key][k];
        td.textContent = `${(100 * value).toFixed(1)} %`;
        if (value > 1 + 1e-6) td.className = "over";
        else if (value >= 0.95) td.className = "high";
        tr.append(td);
      }
      body.append(tr);
    });
    const warnings = $("warnings");
    warnings.replaceChildren();
    const h = document.createElement("h2");
    h.textContent = `Warnings (${d.warnings.length})`;
    warnings.append(h);
    if (d.warnings.length > 0) {
      const ul = document.createElement("ul");
      for (const w of d.warnings) {
        const li = document.createElement("li");
        li.textContent = w;
        ul.append(li);
      }
      warnings.append(ul);
    } else {
      const p = document.createElement("p");
      p.textContent = "None.";
      warnings.append(p);
    }
    $("summary-note").textContent = notes.join(" ");
    $("summary").hidden = false;
  }

  // ------------------------------------------------------------------------------ downloads
  function download(blob, name) {
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = name;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 1000);
  }

  function csv(data) {
    const c = columns(data);
    const head = ["time_from_start"];
    for (const kind of ["position", "velocity", "acceleration"]) {
      for (const n of c.names) head.push(`${n}_${kind}`);
    }
    const speed = numbers(data.tool_speed);
    const withSpeed = speed.length === c.t.length && c.t.length > 0;
    if (withSpeed) head.push("tool_speed");
    const lines = [head.join(",")];
    for (let i = 0; i < c.t.length; i++) {
      const row = [c.t[i], ...c.q[i], ...c.v[i], ...c.a[i]];
      if (withSpeed) row.push(speed[i]);
      lines.push(row.map(String).join(","));
    }
    return `${lines.join("\n")}\n`;
  }

  // ------------------------------------------------------------------------------ actions
  async function loadExamples() {
    const res = await api("GET", "/v1/examples");
    const select = $("example");
    select.replaceChildren();
    if (!res.ok) {
      select.append(new Option("(examples unavailable)", ""));
      setStatus("error", `Could not list the examples: ${res.problem.detail}`);
      return;
    }
    for (const ex of res.data.examples) {
      const opt = new Option(ex.name, ex.name);
      opt.title = ex.summary;
      select.append(opt);
    }
    if (res.data.examples.some((e) => e.name === "square")) select.value = "square";
    showExampleSummary(res.data.examples);
    select.addEventListener("change", () => showExampleSummary(res.data.examples));
    if (!$("request").value.trim() && select.value) await loadExample();
  }

  function showExampleSummary(list) {
    const ex = list.find((e) => e.name === $("example").value);
    $("example-summary").textContent = ex ? ex.summary : "";
  }

  async function loadExample() {
    const name = $("example").value;
    if (!name) return;
    const res = await api("GET", `/v1/examples/${encodeURIComponent(name)}`);
    if (!res.ok) {
      showError(res.problem);
      return;
    }
    $("request").value = JSON.stringify(res.data, null, 1);
    setStatus("idle", `Loaded the example “${name}”. Press Plan.`);
  }

  async function plan() {
    hideError();
    $("summary").hidden = true;
    $("process").hidden = true;
    $("download-json").disabled = true;
    $("download-csv").disabled = true;
    state.response = null;
    let req;
    try {
      req = JSON.parse($("request").value);
    } catch (err) {
      clearTimePlots();
      Plotly.purge($("plot-path"));
      showError({ title: "The request is not valid JSON", detail: err.message, errors: [] });
      setStatus("error", "Fix the request text and plan again.");
      return;
    }
    state.request = req;
    setStatus("planning", "Planning…");
    $("plan").disabled = true;
    try {
      const t0 = performance.now();
      const res = await api("POST", "/v1/plan", req);
      const ms = performance.now() - t0;
      if (!res.ok) {
        clearTimePlots();
        const failing = showError(res.problem);
        await drawPath(req, null, failing, null);
        setStatus("error", `The service refused the plan (${res.status || "no answer"}): ` +
                           `${res.problem.detail}`);
        return;
      }
      state.response = res.data;
      state.responseText = res.text;
      const traj = columns(res.data);
      const notes = [];
      const limits = await effectiveLimits(req);
      if (!limits) notes.push("The robot's limits could not be read: no limit lines drawn.");
      else notes.push("Dashed lines: the limits the plan ran under (overrides and scales applied).");
      const strided = await drawTimePlots(traj, limits);
      if (strided) notes.push(`Plots draw at most ${MAX_DRAWN} samples per trace (evenly strided).`);
      const traced = await tracedPath(req, traj);
      if (!traced) notes.push("The traced path could not be computed (POST /v1/fk failed).");
      const proc = processOf(res.data, req);
      await drawPath(req, traced, null, proc);
      notes.push(await drawToolSpeed(proc, req, traj.t, traced));
      await drawRotation(proc);
      notes.push(showProcess(res.data, req, proc));
      showSummary(res.data, notes.filter((x) => x));
      $("download-json").disabled = false;
      $("download-csv").disabled = false;
      setStatus("done", `Planned ${traj.t.length} samples over ` +
                        `${fmt(res.data.diagnostics.duration)} s in ${ms.toFixed(0)} ms.`);
    } finally {
      $("plan").disabled = false;
    }
  }

  function start() {
    if (!window.Plotly) {
      setStatus("error", "plotly.js did not load from /assets/plotly.min.js: no plots.");
      return;
    }
    $("plan").addEventListener("click", plan);
    $("load-example").addEventListener("click", loadExample);
    $("request").addEventListener("keydown", (e) => {
      if (e.key === "Enter" && (e.ctrlKey || e.metaKey)) plan();
    });
    $("download-json").addEventListener("click", () => {
      if (state.response) {
        download(new Blob([state.responseText], { type: "application/json" }), "trajectory.json");
      }
    });
    $("download-csv").addEventListener("click", () => {
      if (state.response) download(new Blob([csv(state.response)], { type: "text/csv" }),
                                   "trajectory.csv");
    });
    // data-ready on <body>: the page has listed the examples and is ready for input.
    loadExamples().finally(() => { document.body.dataset.ready = "true"; });
  }

  start();
})();
