// The trajectory viewer: send a plan request, plot what comes back. No build step, no framework,
// nothing fetched from outside the service (plotly.js is served by it at /assets/plotly.min.js).
//
// Data flow: request text -> POST /v1/plan -> (limits from GET /v1/robots/{name} or the inline
// model, scaled as the request says) -> four time plots, one trace per joint plus one dashed limit
// trace per joint -> POST /v1/fk on at most FK_POINTS samples -> the traced tool path in 3-D beside
// the requested waypoints. Errors (problem+json) are shown in words; a loc of
// ["body", "waypoints", i, ...] marks waypoint i in the 3-D plot.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  // plotly's default colour sequence: joint j keeps its colour in every plot.
  const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];
  const MAX_DRAWN = 5000; // samples drawn per trace; longer trajectories are drawn with a stride
  const FK_POINTS = 400; // samples sent to /v1/fk for the traced path
  const TIME_PLOTS = ["plot-positions", "plot-velocities", "plot-accelerations", "plot-jerks"];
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
    for (const id of TIME_PLOTS) {
      Plotly.purge($(id));
      $(id).hidden = true;
    }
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
    return { x: p.map((c) => c.x), y: p.map((c) => c.y), z: p.map((c) => c.z) };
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

  function drawPath(req, traced, failing) {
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
    const lines = [head.join(",")];
    for (let i = 0; i < c.t.length; i++) {
      lines.push([c.t[i], ...c.q[i], ...c.v[i], ...c.a[i]].map(String).join(","));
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
        await drawPath(req, null, failing);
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
      await drawPath(req, traced, null);
      showSummary(res.data, notes);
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
