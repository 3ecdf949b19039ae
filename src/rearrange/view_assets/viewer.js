"use strict";
// The rearrange path viewer. Every coordinate comes precomputed from Python (rearrange.view) in world metres;
// this script only interpolates between trajectory samples and draws SVG. It loads nothing.
(() => {
  const NS = "http://www.w3.org/2000/svg";
  const $ = (id) => document.getElementById(id);

  // Requests the page's policy blocked are counted here, so that a reader (or a test) can see them.
  const violations = $("csp-violations");
  document.addEventListener("securitypolicyviolation", (e) => {
    violations.textContent = String(Number(violations.textContent) + 1);
    violations.dataset.blocked = e.blockedURI || e.violatedDirective;
  });

  const D = JSON.parse($("viewer-data").textContent);
  const COLORS = D.colors;
  const TARGET = "#1a9850";
  const OTHER = "#5b84b1";
  const ROBOT_FILL = "#f4a582";
  const ROBOT_EDGE = "#333333";
  const REGION_STYLE = {
    goal: { fill: "rgba(26, 152, 80, 0.2)", stroke: TARGET, dash: null },
    "keep-clear": { fill: "rgba(215, 48, 39, 0.12)", stroke: "#d73027", dash: "5 3" },
  };
  const RANDOM_DASH = "6 3";
  const PLAN_COLOR = "#2166ac"; // the plans an execution followed, drawn as ghosts
  const PLAN_DASH = "4 3";
  const REPLAN_FILL = "#ffd92f";
  const FAIL_COLOR = "#d7191c";

  // --- helpers ----------------------------------------------------------------------------------------
  function el(tag, attrs, parent) {
    const e = document.createElementNS(NS, tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (v !== null && v !== undefined) e.setAttribute(k, String(v));
    }
    if (parent) parent.appendChild(e);
    return e;
  }
  const round4 = (v) => Math.round(v * 1e4) / 1e4;
  function pointsText(flat) {
    const out = [];
    for (let i = 0; i + 1 < flat.length; i += 2) out.push(round4(flat[i]) + "," + round4(flat[i + 1]));
    return out.join(" ");
  }
  function lerp(a, b, f) {
    if (f === 0 || b === undefined) return a;
    const out = new Array(a.length);
    for (let i = 0; i < a.length; i++) out[i] = a[i] + (b[i] - a[i]) * f;
    return out;
  }
  // index i and fraction f with ts[i] <= t < ts[i + 1], clamped to the ends
  function locate(ts, t) {
    const n = ts.length;
    if (n === 0 || t <= ts[0]) return [0, 0];
    if (t >= ts[n - 1]) return [n - 1, 0];
    let lo = 0;
    let hi = n - 1;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (ts[mid] <= t) lo = mid;
      else hi = mid;
    }
    return [lo, (t - ts[lo]) / (ts[lo + 1] - ts[lo])];
  }
  // number of entries of the sorted array `ts` that are <= t
  function countUpTo(ts, t) {
    let lo = 0;
    let hi = ts.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (ts[mid] <= t) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  }
  const fmt = (v) => (typeof v === "number" ? String(round4(v)) : Array.isArray(v) ? "[" + v.map(fmt).join(", ") + "]" : JSON.stringify(v));
  const secs = (v) => v.toFixed(2) + " s";
  function actionName(a) {
    return a.type + (a.object ? " " + a.object : "");
  }
  function actionTip(a) {
    const lines = [
      actionName(a) + "  (action " + (a.index + 1) + " of " + D.actions.length + ", edge " + a.edge + ")",
      "t = " + secs(a.start) + " \u2013 " + secs(a.start + a.duration) + "  (" + secs(a.duration) + ")",
    ];
    for (const [k, v] of Object.entries(a.params || {})) lines.push(k + ": " + fmt(v));
    return lines.join("\n");
  }
  function nonScaling(e) {
    e.setAttribute("vector-effect", "non-scaling-stroke");
    return e;
  }

  // --- the scene --------------------------------------------------------------------------------------
  const svg = $("scene");
  const [ex0, ex1, ey0, ey1] = D.scene.extent;
  const span = Math.max(ex1 - ex0, ey1 - ey0);
  const pad = 0.03 * span;
  svg.setAttribute("viewBox", [ex0 - pad, -(ey1 + pad), ex1 - ex0 + 2 * pad, ey1 - ey0 + 2 * pad].join(" "));
  const world = el("g", { id: "world", transform: "scale(1,-1)" }, svg); // y up, as in the PNG
  const layers = {};
  for (const name of ["static", "traces", "objects", "robot", "marks"]) {
    layers[name] = el("g", { id: "layer-" + name }, world);
  }

  function shape(s, attrs, parent) {
    if (s.shape === "circle") return nonScaling(el("circle", { cx: s.c[0], cy: s.c[1], r: s.r, ...attrs }, parent));
    return nonScaling(el("polygon", { points: pointsText(s.points), ...attrs }, parent));
  }

  const [bx0, bx1, by0, by1] = D.bounds;
  nonScaling(
    el("rect", { x: bx0, y: by0, width: bx1 - bx0, height: by1 - by0, fill: "none", stroke: "#000", "stroke-width": 1.5 }, layers.static),
  );
  for (const region of D.regions) {
    const st = REGION_STYLE[region.kind] || REGION_STYLE.goal;
    const e = shape(region, { fill: st.fill, stroke: st.stroke, "stroke-width": 1.5, "stroke-dasharray": st.dash, class: "region " + region.kind }, layers.static);
    e.dataset.tip = region.label;
  }
  for (const o of D.obstacles) {
    shape(o, { fill: "#000", stroke: "#000", "stroke-width": 1, class: "obstacle" }, layers.static).dataset.tip = "obstacle " + o.name;
  }
  for (const o of D.objects) {
    const e = shape(o.start, { fill: "none", stroke: o.target ? TARGET : OTHER, "stroke-width": 1.2, "stroke-dasharray": "4 3", class: "start" }, layers.static);
    e.dataset.tip = o.name + " at the start";
  }

  // --- trajectories -----------------------------------------------------------------------------------
  const duration = Math.max(0, ...D.trajectories.map((tr) => tr.t[tr.t.length - 1]));
  const jointRadius = 0.006 * span;

  // a group of trajectory k in a layer (a plan's ghost, an outline, is drawn over the executed trajectory)
  function group(layer, k, what, ghost, attrs) {
    return el("g", { id: "traj-" + k + "-" + what, class: ghost ? "ghost" : null, ...attrs }, layer);
  }

  const drawn = D.trajectories.map((tr, k) => {
    const ghost = tr.style === "planned";
    const opacity = k === 0 || ghost ? 1 : 0.55;
    // the robot's path, one polyline per action so that each can be coloured and hovered
    const traces = group(layers.traces, k, "traces", ghost, { class: "traces", opacity: ghost ? 0.7 : opacity });
    const n = tr.t.length;
    let begin = 0;
    for (let i = 1; i <= n; i++) {
      if (i < n && tr.action[i] === tr.action[begin]) continue;
      const a = D.actions[tr.action[begin]];
      const flat = tr.point.slice(2 * Math.max(0, begin - 1), 2 * i);
      if (flat.length >= 4 && ghost) {
        const line = nonScaling(el("polyline", { points: pointsText(flat), fill: "none", stroke: PLAN_COLOR, "stroke-width": 1.5, "stroke-dasharray": PLAN_DASH, "stroke-linejoin": "round", class: "trace planned" }, traces));
        const hit = nonScaling(el("polyline", { points: line.getAttribute("points"), fill: "none", stroke: "transparent", "stroke-width": 9, class: "hit" }, traces));
        const name = (tr.actions || [])[tr.action[begin]];
        hit.dataset.tip = tr.name + (name ? ": " + name + " (its action " + (tr.action[begin] + 1) + ")" : "") + ", from t = " + secs(tr.window[0]);
        hit.dataset.seek = String(tr.t[Math.max(0, begin - 1)]);
      } else if (flat.length >= 4) {
        const type = a ? a.type : "none";
        const line = nonScaling(
          el("polyline", { points: pointsText(flat), fill: "none", stroke: COLORS[type] || COLORS.none, "stroke-width": 2, "stroke-dasharray": type === "random" ? RANDOM_DASH : null, "stroke-linejoin": "round", class: "trace " + type }, traces),
        );
        const hit = nonScaling(el("polyline", { points: line.getAttribute("points"), fill: "none", stroke: "transparent", "stroke-width": 9, class: "hit" }, traces));
        if (a) hit.dataset.tip = actionTip(a);
        if (a) hit.dataset.seek = String(a.start);
      }
      begin = i;
    }
    for (const o of tr.objects) {
      const c = o.center;
      let moved = 0;
      for (let i = 2; i < c.length; i += 2) moved = Math.max(moved, Math.abs(c[i] - c[0]) + Math.abs(c[i + 1] - c[1]));
      if (moved < 1e-3) continue;
      const target = D.objects.find((x) => x.name === o.name)?.target;
      const e = nonScaling(el("polyline", { points: pointsText(c), fill: "none", stroke: ghost ? PLAN_COLOR : target ? TARGET : OTHER, "stroke-width": 1.2, "stroke-dasharray": ghost ? PLAN_DASH : null, opacity: 0.8, class: "object-trace" }, traces));
      e.dataset.tip = "trace of " + o.name + (ghost ? " in the " + tr.name : "");
    }
    // the moving objects and the robot
    const objectLayer = group(layers.objects, k, "objects", ghost);
    const robotLayer = group(layers.robot, k, "robot", ghost);
    const objects = tr.objects.map((o, j) => {
      const target = D.objects.find((x) => x.name === o.name)?.target;
      const attrs = ghost
        ? { id: "object-" + k + "-" + j, fill: "none", stroke: PLAN_COLOR, "stroke-width": 1.2, "stroke-dasharray": PLAN_DASH, class: "object planned" }
        : { id: "object-" + k + "-" + j, fill: target ? TARGET : OTHER, "fill-opacity": 0.9, stroke: "#000", "stroke-width": 0.8, opacity: opacity, class: "object" };
      const e = o.shape === "circle" ? el("circle", { ...attrs, r: o.r }, objectLayer) : el("polygon", attrs, objectLayer);
      nonScaling(e).dataset.tip = o.name + (ghost ? " where the " + tr.name + " expects it" : "");
      e.dataset.name = o.name;
      return e;
    });
    const parts = D.robot.parts.map((p, j) => {
      const attrs = {
        id: "robot-" + k + "-" + j,
        fill: p.closed && p.fill && !ghost ? ROBOT_FILL : "none",
        stroke: ghost ? PLAN_COLOR : ROBOT_EDGE,
        "stroke-width": ghost ? Math.min(p.width, 2) : p.width,
        "stroke-dasharray": ghost ? PLAN_DASH : null,
        "stroke-linejoin": "round",
        "stroke-linecap": "round",
        opacity: opacity,
        class: "robot " + p.name + (ghost ? " planned" : ""),
      };
      const e = nonScaling(el(p.closed ? "polygon" : "polyline", attrs, robotLayer));
      e.dataset.tip = (ghost ? tr.name + ": robot " : "robot: ") + p.name;
      e.dataset.part = p.name;
      const joints = [];
      if (p.joints) {
        const g = el("g", { id: "robot-" + k + "-" + j + "-joints", class: "joints", opacity: opacity }, robotLayer);
        for (let v = 0; v < tr.robot[j][0].length / 2; v++) joints.push(el("circle", { r: jointRadius, fill: ghost ? "none" : ROBOT_FILL, stroke: ghost ? PLAN_COLOR : ROBOT_EDGE, "stroke-width": 1 }, g));
        joints.forEach(nonScaling);
      }
      return { e, joints };
    });
    return { tr, objects, parts, shown: [objectLayer, robotLayer], traces: ghost ? traces : null };
  });
  // a plan's trace is shown while the plan is followed, or always with "every plan"
  const everyPlan = $("show-every-plan");
  $("plans-toggle").hidden = !D.trajectories.some((tr) => tr.style === "planned");

  function drawAt(t) {
    for (const { tr, objects, parts, shown, traces } of drawn) {
      // a plan is shown from the time it took over until the next one did
      const w = tr.window;
      const visible = !w || (t >= w[0] && (w[1] === null || t < w[1]));
      for (const g of shown) g.setAttribute("display", visible ? "inline" : "none");
      if (traces) traces.setAttribute("display", visible || everyPlan.checked ? "inline" : "none");
      if (!visible) continue;
      const [i, f] = locate(tr.t, t);
      tr.objects.forEach((o, j) => {
        if (o.shape === "circle") {
          const c = lerp(tr.objects[j].center.slice(2 * i, 2 * i + 2), o.center.slice(2 * i + 2, 2 * i + 4), f);
          objects[j].setAttribute("cx", round4(c[0]));
          objects[j].setAttribute("cy", round4(c[1]));
        } else {
          objects[j].setAttribute("points", pointsText(lerp(o.points[i], o.points[i + 1], f)));
        }
      });
      parts.forEach(({ e, joints }, j) => {
        const flat = lerp(tr.robot[j][i], tr.robot[j][i + 1], f);
        e.setAttribute("points", pointsText(flat));
        joints.forEach((c, v) => {
          c.setAttribute("cx", round4(flat[2 * v]));
          c.setAttribute("cy", round4(flat[2 * v + 1]));
        });
      });
    }
  }

  // --- timeline, controls -----------------------------------------------------------------------------
  const slider = $("time");
  slider.max = String(duration);
  const timeline = $("timeline");
  const cursor = $("cursor");
  const blocks = D.actions.map((a) => {
    const b = document.createElement("div");
    b.className = "action " + a.type;
    b.style.left = (duration > 0 ? (100 * a.start) / duration : 0) + "%";
    b.style.width = (duration > 0 ? (100 * a.duration) / duration : 0) + "%";
    const color = COLORS[a.type] || COLORS.none;
    b.style.background = a.type === "random" ? "repeating-linear-gradient(90deg, " + color + " 0 6px, #c9b3d6 6px 9px)" : color;
    b.dataset.tip = actionTip(a);
    timeline.appendChild(b);
    return b;
  });

  // --- an execution's replans and failure, a robustness report's failed worlds ---------------------------
  const X = D.execution;
  const R = D.robustness;
  const markSize = 0.012 * span;
  function label(text, x, y, parent) {
    // text is drawn upright in the y-up world: flip it back
    const e = el("text", { transform: "translate(" + round4(x) + "," + round4(y) + ") scale(1,-1)", "font-size": round4(1.6 * markSize), "text-anchor": "middle", "dominant-baseline": "central", class: "mark-label" }, parent);
    e.textContent = text;
    return e;
  }
  function cross(x, y, d, attrs, parent) {
    return nonScaling(el("path", { d: "M" + round4(x - d) + "," + round4(y - d) + "L" + round4(x + d) + "," + round4(y + d) + "M" + round4(x - d) + "," + round4(y + d) + "L" + round4(x + d) + "," + round4(y - d), fill: "none", ...attrs }, parent));
  }
  function timelineTick(id, t, cls, tip) {
    const b = document.createElement("div");
    b.id = id;
    b.className = "tick " + cls;
    b.style.left = (duration > 0 ? (100 * t) / duration : 0) + "%";
    b.dataset.tip = tip;
    timeline.appendChild(b);
    return b;
  }
  if (X) {
    const marks = el("g", { id: "replan-marks" }, layers.marks);
    const list = $("replans");
    for (const r of X.replans) {
      timelineTick("replan-tick-" + r.n, r.time, "replan " + r.kind, r.text);
      if (r.point) {
        const g = el("g", { id: "replan-mark-" + r.n, class: "replan-mark " + r.kind }, marks);
        nonScaling(el("circle", { cx: r.point[0], cy: r.point[1], r: markSize, fill: REPLAN_FILL, stroke: "#000", "stroke-width": 1.2 }, g));
        label(String(r.n), r.point[0], r.point[1], g);
        g.dataset.tip = r.text;
        g.dataset.seek = String(r.time);
        g.dataset.x = String(r.point[0]);
        g.dataset.y = String(r.point[1]);
        g.dataset.time = String(r.time);
      }
      const item = document.createElement("li");
      item.textContent = r.text;
      item.dataset.seek = String(r.time);
      list.appendChild(item);
    }
    list.hidden = X.replans.length === 0;
    list.addEventListener("click", (e) => {
      const hit = e.target.closest("[data-seek]");
      if (hit) {
        pause();
        setTime(Number(hit.dataset.seek));
      }
    });
    if (X.failureMark && X.failureMark.point) {
      const [fx, fy] = X.failureMark.point;
      const g = el("g", { id: "failure-mark" }, layers.marks);
      cross(fx, fy, markSize, { stroke: FAIL_COLOR, "stroke-width": 3 }, g);
      g.dataset.tip = X.failure;
      g.dataset.seek = String(X.failureMark.time);
      timelineTick("failure-tick", X.failureMark.time, "failure", X.failure);
    }
    const verdict = $("verdict");
    const how = X.replan ? "with replanning (tolerance " + X.tolerance + " m)" : "open loop (no replanning)";
    const bits = ["executed in world " + X.world + " " + how + ": " + (X.goalReached ? "every goal condition holds" : "failed: " + X.failure)];
    bits.push(X.edgesExecuted + " edges executed", X.replans.length + (X.replans.length === 1 ? " replan" : " replans"));
    if (X.planTime !== null) bits.push(secs(X.planTime) + " planning");
    verdict.textContent = bits.join("  \u00b7  ");
    verdict.className = X.goalReached ? "ok" : "fail";
    verdict.hidden = false;
  }
  if (R) {
    const g = el("g", { id: "robustness-marks" }, layers.marks);
    R.marks.forEach((m, i) => {
      let e;
      if (m.kind === "invalid") e = cross(m.point[0], m.point[1], 0.6 * markSize, { stroke: FAIL_COLOR, "stroke-width": 2, class: "failure invalid" }, g);
      else e = nonScaling(el("circle", { cx: m.point[0], cy: m.point[1], r: 0.6 * markSize, fill: "none", stroke: "#e66101", "stroke-width": 2, class: "failure goal" }, g));
      e.id = "world-failure-" + i;
      e.dataset.tip = m.text;
      if (m.time !== undefined) {
        e.dataset.seek = String(m.time);
        timelineTick("world-failure-tick-" + i, m.time, "world-failure", m.text);
      }
    });
    const pct = (v) => (100 * v).toFixed(1) + "%";
    const bits = [
      "open loop in " + R.valid + " perturbed worlds (seed " + R.seed + "): " + R.successes + " reach the goal, " + pct(R.rate) + " (95% interval " + pct(R.interval[0]) + "\u2013" + pct(R.interval[1]) + ")",
    ];
    if (R.invalidStarts) bits.push(R.invalidStarts + " of " + R.trials + " drawn starts impossible");
    const failed = Object.entries(R.byWhat).map(([k, v]) => k + " \u00d7" + v);
    if (failed.length) bits.push("failed: " + failed.join(", "));
    if (R.nominal) bits.push("nominal world: " + R.nominal);
    const summary = $("robustness");
    summary.textContent = bits.join("  \u00b7  ");
    summary.hidden = false;
    $("robustness-toggle").hidden = R.marks.length === 0;
    $("show-failures").addEventListener("change", (e) => g.setAttribute("display", e.target.checked ? "inline" : "none"));
  }

  let current = -1;
  const state = { t: 0, playing: false, speed: 4 };

  function actionAt(t) {
    const tr = D.trajectories[0];
    if (!tr || tr.action.length === 0) return -1;
    const [i] = locate(tr.t, t);
    return tr.action[i];
  }

  function setTime(t) {
    t = Math.min(Math.max(Number(t) || 0, 0), duration);
    state.t = t;
    if (Number(slider.value) !== t) slider.value = String(t);
    drawAt(t);
    const ai = actionAt(t);
    if (ai !== current) {
      if (blocks[current]) blocks[current].classList.remove("current");
      if (blocks[ai]) blocks[ai].classList.add("current");
      current = ai;
    }
    const a = D.actions[ai];
    $("time-label").textContent =
      "t = " + t.toFixed(2) + " s of " + duration.toFixed(2) + " s" + (a ? "  \u00b7  " + actionName(a) + "  (action " + (ai + 1) + " of " + D.actions.length + ")" : "");
    cursor.style.left = (duration > 0 ? (100 * t) / duration : 0) + "%";
    svg.dataset.time = String(t);
  }

  const playButton = $("play");
  let lastFrame = null;
  function tick(now) {
    if (!state.playing) return;
    if (lastFrame !== null) {
      setTime(state.t + ((now - lastFrame) / 1000) * state.speed);
      if (state.t >= duration) return pause();
    }
    lastFrame = now;
    requestAnimationFrame(tick);
  }
  function play() {
    if (duration <= 0) return;
    if (state.t >= duration) setTime(0);
    state.playing = true;
    lastFrame = null;
    playButton.textContent = "Pause";
    requestAnimationFrame(tick);
  }
  function pause() {
    state.playing = false;
    playButton.textContent = "Play";
  }
  function step(direction) {
    pause();
    const ts = D.trajectories[0].t;
    const [i, f] = locate(ts, state.t);
    const j = direction > 0 ? Math.min(ts.length - 1, i + 1) : f > 0 ? i : Math.max(0, i - 1);
    setTime(ts[j]);
  }
  playButton.addEventListener("click", () => (state.playing ? pause() : play()));
  $("step-back").addEventListener("click", () => step(-1));
  $("step-forward").addEventListener("click", () => step(1));
  slider.addEventListener("input", () => {
    pause();
    setTime(Number(slider.value));
  });
  const speed = $("speed");
  state.speed = Number(speed.value);
  speed.addEventListener("change", () => (state.speed = Number(speed.value)));
  timeline.addEventListener("click", (e) => {
    const box = timeline.getBoundingClientRect();
    pause();
    setTime(((e.clientX - box.left) / box.width) * duration);
  });
  svg.addEventListener("click", (e) => {
    const hit = e.target.closest && e.target.closest("[data-seek]");
    if (hit) {
      pause();
      setTime(Number(hit.dataset.seek));
    }
  });
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLSelectElement) return;
    if (e.key === " ") {
      e.preventDefault();
      state.playing ? pause() : play();
    } else if (e.key === "ArrowRight" && !(e.target instanceof HTMLInputElement)) step(1);
    else if (e.key === "ArrowLeft" && !(e.target instanceof HTMLInputElement)) step(-1);
  });
  everyPlan.addEventListener("change", () => drawAt(state.t));
  $("show-traces").addEventListener("change", (e) => layers.traces.setAttribute("display", e.target.checked ? "inline" : "none"));

  // tooltips: any element with data-tip
  const tooltip = $("tooltip");
  function showTip(e) {
    const hit = e.target.closest && e.target.closest("[data-tip]");
    if (!hit) {
      tooltip.hidden = true;
      return;
    }
    tooltip.textContent = hit.dataset.tip;
    tooltip.hidden = false;
    const x = Math.min(e.clientX + 14, window.innerWidth - tooltip.offsetWidth - 4);
    const y = Math.min(e.clientY + 14, window.innerHeight - tooltip.offsetHeight - 4);
    tooltip.style.left = x + "px";
    tooltip.style.top = y + "px";
    tooltip.style.position = "fixed";
  }
  for (const target of [svg, timeline]) {
    target.addEventListener("mousemove", showTip);
    target.addEventListener("mouseleave", () => (tooltip.hidden = true));
  }

  // --- the search tree --------------------------------------------------------------------------------
  // Drawn on a canvas beneath the SVG (a tree may have a hundred thousand edges), through the same world ->
  // screen transform the browser applies to the SVG drawing.
  const T = D.tree;
  let drawTree = () => {};
  if (T) {
    $("tree-controls").hidden = false;
    const canvas = document.createElement("canvas");
    canvas.id = "tree";
    $("stage").insertBefore(canvas, svg);
    // a CPU canvas: rasterising many thin lines is fast in software, slow through an emulated GPU
    const ctx = canvas.getContext("2d", { willReadFrequently: true });
    const show = { robot: true, object: true, samples: false };
    const treeSlider = $("tree-time");
    treeSlider.max = String(T.planTime);
    treeSlider.value = String(T.planTime);
    let treeTime = T.planTime;

    drawTree = (tp) => {
      treeTime = tp;
      const dpr = window.devicePixelRatio || 1;
      const w = svg.clientWidth;
      const h = svg.clientHeight;
      canvas.style.width = w + "px";
      canvas.style.height = h + "px";
      if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
        canvas.width = Math.round(w * dpr);
        canvas.height = Math.round(h * dpr);
      }
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.clearRect(0, 0, canvas.width, canvas.height);
      // world metres -> canvas pixels
      const m = world.getScreenCTM();
      const box = canvas.getBoundingClientRect();
      const A = m.a * dpr, B = m.b * dpr, Cc = m.c * dpr, Dd = m.d * dpr;
      const E = (m.e - box.left) * dpr, F = (m.f - box.top) * dpr;
      const X = (a, i) => A * a[2 * i] + Cc * a[2 * i + 1] + E;
      const Y = (a, i) => B * a[2 * i] + Dd * a[2 * i + 1] + F;

      const count = Math.max(1, countUpTo(T.time, tp)); // the root is there from the start
      const edges = { robot: [0, 0, 0, 0], object: [0, 0, 0, 0] };
      // Edges stay at most one device pixel wide: the rasteriser's hairline path draws a hundred thousand of
      // them in a fraction of a second, where wider strokes of one long path take many seconds.
      const layer = (name, pts, alpha, moving) => {
        ctx.lineWidth = 1;
        ctx.globalAlpha = alpha;
        for (let code = 1; code < T.types.length; code++) {
          ctx.strokeStyle = COLORS[T.types[code]];
          ctx.beginPath();
          for (let i = 1; i < count; i++) {
            if (T.type[i] !== code) continue;
            const p = T.parent[i];
            if (moving && Math.abs(pts[2 * i] - pts[2 * p]) + Math.abs(pts[2 * i + 1] - pts[2 * p + 1]) <= 1e-3) continue;
            ctx.moveTo(X(pts, p), Y(pts, p));
            ctx.lineTo(X(pts, i), Y(pts, i));
            edges[name][code]++;
          }
          ctx.stroke();
        }
        ctx.globalAlpha = 0.7;
        ctx.fillStyle = name === "robot" ? "#555555" : TARGET;
        const r = (name === "robot" ? 1.2 : 1.5) * dpr;
        for (let i = 0; i < count; i++) {
          if (moving && i > 0 && Math.abs(pts[2 * i] - pts[2 * T.parent[i]]) + Math.abs(pts[2 * i + 1] - pts[2 * T.parent[i] + 1]) <= 1e-3) continue;
          ctx.fillRect(X(pts, i) - r, Y(pts, i) - r, 2 * r, 2 * r);
        }
      };
      if (show.robot) layer("robot", T.robot, 0.45, false);
      if (show.object) layer("object", T.object, 0.8, true);
      const cross = (a, i, d) => {
        const x = X(a, i);
        const y = Y(a, i);
        ctx.moveTo(x - d, y - d);
        ctx.lineTo(x + d, y + d);
        ctx.moveTo(x - d, y + d);
        ctx.lineTo(x + d, y - d);
      };
      const ns = countUpTo(T.samples.time, tp);
      if (show.samples) {
        ctx.globalAlpha = 0.6;
        ctx.lineWidth = 1;
        for (const [pts, color] of [[T.samples.robot, "#666666"], [T.samples.object, TARGET]]) {
          ctx.strokeStyle = color;
          ctx.beginPath();
          for (let e = 0; e < ns; e++) cross(pts, e, 4 * dpr);
          ctx.stroke();
        }
      }
      // the latest extension that added nodes: x_near -> its new nodes, and its x_rand (a cross, dashed from x_near)
      const e = T.extension[count - 1];
      let latest = 0;
      if (e >= 0 && tp < T.planTime) {
        ctx.globalAlpha = 1;
        ctx.strokeStyle = "#000000";
        ctx.lineWidth = 2 * dpr;
        ctx.beginPath();
        for (let i = count - 1; i > 0 && T.extension[i] === e; i--, latest++) {
          ctx.moveTo(X(T.robot, T.parent[i]), Y(T.robot, T.parent[i]));
          ctx.lineTo(X(T.robot, i), Y(T.robot, i));
        }
        ctx.stroke();
        ctx.lineWidth = 1.5 * dpr;
        ctx.setLineDash([3 * dpr, 2 * dpr]);
        ctx.beginPath();
        cross(T.samples.robot, e, 8 * dpr);
        ctx.moveTo(X(T.robot, T.parent[count - 1]), Y(T.robot, T.parent[count - 1]));
        ctx.lineTo(X(T.samples.robot, e), Y(T.samples.robot, e));
        ctx.stroke();
        ctx.setLineDash([]);
      }
      ctx.globalAlpha = 1;
      // what is drawn, for a reader of the DOM (and the tests)
      canvas.dataset.nodes = String(count);
      canvas.dataset.samples = String(ns);
      canvas.dataset.latest = String(latest);
      canvas.dataset.robotEdges = edges.robot.join(",");
      canvas.dataset.objectEdges = edges.object.join(",");
      $("tree-label").textContent =
        "tree at " + tp.toFixed(2) + " s of " + T.planTime.toFixed(2) + " s: " + count + " of " + T.size + " nodes, " + ns + " of " + T.samples.time.length + " extensions";
    };
    // a big tree takes a while to draw: draw once per frame, at the slider's latest value
    let pending = false;
    treeSlider.addEventListener("input", () => {
      treeTime = Number(treeSlider.value);
      if (pending) return;
      pending = true;
      requestAnimationFrame(() => {
        pending = false;
        drawTree(treeTime);
      });
    });
    const toggle = (id, key) =>
      $(id).addEventListener("change", (e) => {
        show[key] = e.target.checked;
        drawTree(treeTime);
      });
    toggle("show-tree-robot", "robot");
    toggle("show-tree-object", "object");
    toggle("show-samples", "samples");
    window.addEventListener("resize", () => drawTree(treeTime));
    drawTree(T.planTime);
  }

  // --- header and legend ------------------------------------------------------------------------------
  $("title").textContent = D.title;
  const s = D.stats;
  const bits = [D.scene.description];
  if (s.iterations !== undefined) bits.push(s.iterations + " iterations, " + s.nodes + " nodes");
  const main = D.trajectories[0];
  if (D.actions.length) bits.push(D.actions.length + " actions over " + secs(main.t[main.t.length - 1]));
  $("summary").textContent = bits.filter(Boolean).join("  \u00b7  ");
  const legend = $("legend");
  function key(cls, label, color, dashed) {
    const k = document.createElement("span");
    k.className = "key";
    const sw = document.createElement("span");
    sw.className = "swatch " + cls;
    if (color) sw.style.background = dashed ? "repeating-linear-gradient(90deg, " + color + " 0 5px, transparent 5px 8px)" : color;
    k.append(sw, document.createTextNode(label));
    legend.appendChild(k);
  }
  key("line", "random action", COLORS.random, true);
  key("line", "transit", COLORS.transit);
  key("line", "push", COLORS.push);
  for (const kind of new Set(D.regions.map((r) => r.kind))) key(kind, kind === "goal" ? "goal region" : kind + " region");
  key("target", "goal object");
  if (D.objects.some((o) => !o.target)) key("other", "other objects");
  key("robot", X ? "robot, as executed" : "robot");
  if (T) key("sample", "x_rand samples (robot, goal object)");
  if (D.trajectories.some((tr) => tr.style === "planned")) key("planned", "plan followed (its prediction), shown from when it took over");
  if (X && X.replans.length) key("replan", "replan (where the robot was, when)");
  if (X && X.failureMark) key("failure", "where the execution failed");
  if (R && R.marks.some((m) => m.kind === "invalid")) key("failure", "a world's invalid step (robot)");
  if (R && R.marks.some((m) => m.kind === "goal")) key("goal-miss", "a world's goal object, where it ended");

  setTime(0);
  window.rearrangeViewer = { seek: setTime, play, pause, duration, drawTree, data: D };
  document.body.dataset.ready = "1";
})();
