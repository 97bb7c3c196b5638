// boomplan report page: draws the embedded run (no library, no network).
// The boom's geometry is model.md 3 over the sampled shape tables, the same
// arithmetic in the same order as `geometry` in src/report/html.rs.
(function () {
  "use strict";
  var NS = "http://www.w3.org/2000/svg";
  var data = JSON.parse(document.getElementById("boomplan-data").textContent);
  var SIM = "#1f5fbf", PLAN = "#8a8a8a", BAD = "#c0211b", CYL = "#e08a00";
  var PALETTE = ["#1f5fbf", "#e08a00", "#2a9d47", "#8e44ad", "#d6336c", "#17a2b8", "#6c757d", "#8c564b", "#bcbd22", "#343a40"];

  function el(name, attrs, parent) {
    var e = document.createElementNS(NS, name);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function html(name, text, parent, cls) {
    var e = document.createElement(name);
    if (text !== undefined && text !== null) e.textContent = text;
    if (cls) e.className = cls;
    if (parent) parent.appendChild(e);
    return e;
  }

  // R_i(x_k) = o_i + A(theta_i) [x_k - 1/2 q^T G_k q, phi_k^T q]; o_{i+1} = R_i(l_i)
  function geometry(z, mag) {
    var boom = data.boom, o = boom.base.slice(), theta = 0;
    var g = { links: [], joints: [o.slice()], theta: [], cylinders: [] };
    boom.links.forEach(function (l, i) {
      var alpha = z[l.offset], m = l.modes, q = [];
      theta += alpha;
      for (var p = 0; p < m; p++) q.push(mag * z[l.offset + 1 + p]);
      var c = Math.cos(theta), s = Math.sin(theta), pts = [];
      for (var k = 0; k < l.x.length; k++) {
        var u = 0, v = 0;
        for (var a = 0; a < m; a++) {
          var sa = 0;
          for (var b = 0; b < m; b++) sa += l.g[k][a * m + b] * q[b];
          u -= 0.5 * sa * q[a];
          v += l.phi[k][a] * q[a];
        }
        var r = (boom.paper && k + 1 === l.x.length) ? [l.length, 0] : [l.x[k] + u, v];
        pts.push([o[0] + (c * r[0] - s * r[1]), o[1] + (s * r[0] + c * r[1])]);
      }
      boom.cylinders.forEach(function (cy) {
        if (cy.joint !== i) return;
        var cp = Math.cos(theta - alpha), sp = Math.sin(theta - alpha);
        g.cylinders.push([
          [o[0] + (cp * cy.a[0] - sp * cy.a[1]), o[1] + (sp * cy.a[0] + cp * cy.a[1])],
          [o[0] + (c * cy.b[0] - s * cy.b[1]), o[1] + (s * cy.b[0] + c * cy.b[1])]
        ]);
      });
      g.theta.push(theta);
      o = pts[pts.length - 1];
      g.joints.push(o.slice());
      g.links.push(pts);
      if (!boom.paper) for (var j = 0; j < m; j++) theta += l.tip_slope[j] * q[j];
    });
    return g;
  }

  // ---------- the boom view: equal axes, metres ----------
  var svg = document.getElementById("boom");
  var W = 900, H = 520, PAD = 24;
  var fr = data.frames, nf = fr.t.length;
  var xs = [], ys = [];
  function addPt(p) { if (isFinite(p[0]) && isFinite(p[1])) { xs.push(p[0]); ys.push(p[1]); } }
  var step = Math.max(1, Math.floor(nf / 80));
  for (var k = 0; k < nf; k += step) {
    [fr.sim[k], fr.plan[k]].forEach(function (z) {
      var g = geometry(z, 1);
      g.links.forEach(function (pts) { pts.forEach(addPt); });
      g.cylinders.forEach(function (c) { addPt(c[0]); addPt(c[1]); });
    });
  }
  [fr.sim[nf - 1], fr.plan[nf - 1]].forEach(function (z) { geometry(z, 1).joints.forEach(addPt); });
  data.sim_tip.forEach(addPt); data.plan_tip.forEach(addPt); data.waypoints.forEach(addPt);
  ys.push(data.boom.ground_y);
  var x0 = Math.min.apply(null, xs), x1 = Math.max.apply(null, xs);
  var y0 = Math.min.apply(null, ys), y1 = Math.max.apply(null, ys);
  var span = Math.max(x1 - x0, y1 - y0, 1e-3);
  x0 -= 0.04 * span; x1 += 0.04 * span; y0 -= 0.06 * span; y1 += 0.04 * span;
  var scale = Math.min((W - 2 * PAD) / (x1 - x0), (H - 2 * PAD) / (y1 - y0));
  var ox = PAD + ((W - 2 * PAD) - scale * (x1 - x0)) / 2, oy = H - PAD - ((H - 2 * PAD) - scale * (y1 - y0)) / 2;
  function toPx(x, y) { return [ox + (x - x0) * scale, oy - (y - y0) * scale]; }
  svg.dataset.scale = scale; svg.dataset.x0 = x0; svg.dataset.y0 = y0; svg.dataset.ox = ox; svg.dataset.oy = oy;
  function ptsAttr(pts) {
    return pts.map(function (p) { var q = toPx(p[0], p[1]); return q[0].toFixed(2) + "," + q[1].toFixed(2); }).join(" ");
  }

  var gy = toPx(0, data.boom.ground_y)[1];
  el("rect", { x: 0, y: gy, width: W, height: Math.max(0, H - gy), fill: "#efe6d6" }, svg);
  if (data.boom.clearance > 0) {
    var cy = toPx(0, data.boom.ground_y + data.boom.clearance)[1];
    el("rect", { x: 0, y: cy, width: W, height: Math.max(0, gy - cy), fill: "#f7c873", "fill-opacity": 0.35, "class": "clearance-band" }, svg);
  }
  el("line", { x1: 0, x2: W, y1: gy, y2: gy, stroke: "#7a5c2e", "stroke-width": 2 }, svg);
  // scale bar
  var bar = Math.pow(10, Math.floor(Math.log10(span / 4)));
  if (span / bar > 20) bar *= 5; else if (span / bar > 8) bar *= 2;
  var bx = W - PAD - bar * scale, byy = H - 8;
  el("line", { x1: bx, x2: W - PAD, y1: byy, y2: byy, stroke: "#333", "stroke-width": 2 }, svg);
  el("text", { x: bx, y: byy - 4 }, svg).textContent = bar + " m";

  el("polyline", { id: "plan-track", points: ptsAttr(data.plan_tip), fill: "none", stroke: PLAN, "stroke-width": 1.5, "stroke-dasharray": "5 4" }, svg);
  el("polyline", { id: "sim-track", points: ptsAttr(data.sim_tip), fill: "none", stroke: SIM, "stroke-width": 1.2, "stroke-opacity": 0.7 }, svg);
  data.waypoints.forEach(function (w) {
    var p = toPx(w[0], w[1]);
    el("circle", { cx: p[0], cy: p[1], r: 4, fill: "#fff", stroke: "#222", "stroke-width": 1.5, "class": "waypoint" }, svg);
  });
  var planLinks = data.boom.links.map(function (l, i) {
    return el("polyline", { "class": "link plan", "data-link": i, fill: "none", stroke: PLAN, "stroke-width": 3, "stroke-dasharray": "7 4", "stroke-linejoin": "round" }, svg);
  });
  // brackets: each pin joined to the axis of the frame it is fixed in
  var brackets = data.boom.cylinders.map(function () {
    return [0, 1].map(function () { return el("line", { "class": "bracket", stroke: "#9a9a9a", "stroke-width": 2 }, svg); });
  });
  var cyls = data.boom.cylinders.map(function (c) {
    return el("line", { "class": "cyl", "data-joint": c.joint, stroke: CYL, "stroke-width": 5, "stroke-linecap": "round" }, svg);
  });
  var simLinks = data.boom.links.map(function (l, i) {
    return el("polyline", { "class": "link sim", "data-link": i, fill: "none", stroke: SIM, "stroke-width": 4, "stroke-linejoin": "round", "stroke-linecap": "round" }, svg);
  });
  var joints = data.boom.links.map(function (l, i) {
    return el("circle", { "class": "joint", "data-joint": i, r: 4.5, fill: "#fff", stroke: SIM, "stroke-width": 2 }, svg);
  });
  var tipDot = el("circle", { id: "tip", r: 5, fill: SIM }, svg);
  var planTipDot = el("circle", { id: "plan-tip", r: 4, fill: "none", stroke: PLAN, "stroke-width": 2 }, svg);

  var legend = document.getElementById("legend");
  [["simulated boom", SIM], ["planned boom", PLAN], ["cylinders (pin to pin)", CYL], ["ground", "#7a5c2e"], ["clearance band", "#f7c873"]].forEach(function (e) {
    var s = html("span", null, legend); var i = html("i", null, s); i.style.borderColor = e[1]; s.appendChild(document.createTextNode(e[0]));
  });
  html("span", "tip tracks: blue simulated, grey dashed planned; circles: waypoints", legend);

  // ---------- state ----------
  var slider = document.getElementById("slider"), timeEl = document.getElementById("time");
  var magEl = document.getElementById("mag"), playEl = document.getElementById("play"), speedEl = document.getElementById("speed");
  slider.max = nf - 1;
  var state = { frame: 0, t: fr.t[0], playing: false, mag: 1 };
  var cursors = [];

  function draw() {
    var k = state.frame, mag = state.mag;
    var gs = geometry(fr.sim[k], mag), gp = geometry(fr.plan[k], mag);
    gp.links.forEach(function (pts, i) { planLinks[i].setAttribute("points", ptsAttr(pts)); });
    gs.links.forEach(function (pts, i) { simLinks[i].setAttribute("points", ptsAttr(pts)); });
    gs.cylinders.forEach(function (c, i) {
      var a = toPx(c[0][0], c[0][1]), b = toPx(c[1][0], c[1][1]);
      var cy = data.boom.cylinders[i], j = cy.joint, o = gs.joints[j];
      var th = gs.theta[j], al = fr.sim[k][data.boom.links[j].offset];
      [[cy.a[0], th - al, a], [cy.b[0], th, b]].forEach(function (e, s) {
        var f = toPx(o[0] + e[0] * Math.cos(e[1]), o[1] + e[0] * Math.sin(e[1])), ln = brackets[i][s];
        ln.setAttribute("x1", f[0]); ln.setAttribute("y1", f[1]); ln.setAttribute("x2", e[2][0]); ln.setAttribute("y2", e[2][1]);
      });
      cyls[i].setAttribute("x1", a[0]); cyls[i].setAttribute("y1", a[1]);
      cyls[i].setAttribute("x2", b[0]); cyls[i].setAttribute("y2", b[1]);
    });
    var band = data.boom.ground_y + data.boom.clearance;
    joints.forEach(function (j, i) {
      var p = gs.joints[i], q = toPx(p[0], p[1]);
      j.setAttribute("cx", q[0]); j.setAttribute("cy", q[1]);
      j.setAttribute("stroke", i > 0 && p[1] < band ? BAD : SIM);
    });
    var tp = gs.joints[gs.joints.length - 1], tq = toPx(tp[0], tp[1]);
    tipDot.setAttribute("cx", tq[0]); tipDot.setAttribute("cy", tq[1]);
    var pp = gp.joints[gp.joints.length - 1], pq = toPx(pp[0], pp[1]);
    planTipDot.setAttribute("cx", pq[0]); planTipDot.setAttribute("cy", pq[1]);
    slider.value = k;
    timeEl.textContent = "t = " + state.t.toFixed(2) + " s" + (state.t > data.motion_end + 1e-9 ? " (settling)" : "");
    cursors.forEach(function (c) { c(state.t); });
  }
  function frameAt(t) {
    var lo = 0, hi = nf - 1;
    if (t >= fr.t[hi]) return hi;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (fr.t[mid] <= t) lo = mid; else hi = mid; }
    return lo;
  }
  function setFrame(k) { state.frame = Math.max(0, Math.min(nf - 1, k)); state.t = fr.t[state.frame]; draw(); }
  function setTime(t) { state.t = Math.max(fr.t[0], Math.min(fr.t[nf - 1], t)); state.frame = frameAt(state.t); draw(); }

  slider.addEventListener("input", function () { setFrame(parseInt(slider.value, 10)); });
  magEl.addEventListener("input", function () {
    var v = parseFloat(magEl.value);
    state.mag = isFinite(v) && v >= 0 ? v : 1; draw();
  });
  var last = null;
  function tick(now) {
    if (!state.playing) return;
    if (last !== null) {
      var t = state.t + (now - last) / 1000 * parseFloat(speedEl.value);
      if (t >= fr.t[nf - 1]) { setTime(fr.t[nf - 1]); pause(); return; }
      setTime(t);
    }
    last = now;
    requestAnimationFrame(tick);
  }
  function play() {
    if (state.frame >= nf - 1) setFrame(0);
    state.playing = true; last = null; playEl.textContent = "pause"; requestAnimationFrame(tick);
  }
  function pause() { state.playing = false; playEl.textContent = "play"; }
  playEl.addEventListener("click", function () { if (state.playing) pause(); else play(); });

  // ---------- summary ----------
  var verdict = document.getElementById("verdict");
  if (data.passed === true) html("span", "check: pass", verdict, "pass");
  else if (data.passed === false) html("span", "check: FAIL", verdict, "fail");
  else html("span", "not judged (this run has no [check] verdict)", verdict);
  if (data.failures.length) {
    var ul = html("ul", null, verdict, "fail");
    data.failures.forEach(function (f) { html("li", f, ul); });
  }
  var broken = [];
  data.plots.forEach(function (p) { broken = broken.concat(p.broken); });
  if (broken.length) {
    html("div", "limits broken (drawn red in the plots):", verdict, "fail");
    var ub = html("ul", null, verdict, "fail");
    broken.forEach(function (f) { html("li", f, ub); });
  }
  var tab = document.getElementById("summary");
  data.summary.forEach(function (r) {
    var tr = html("tr", null, tab); html("th", r[0], tr); html("td", r[1], tr);
  });
  var tr = html("tr", null, tab); html("th", "samples", tr);
  html("td", data.samples.plan + " planned, " + data.samples.sim + " simulated (drawn: " + nf + " frames)", tr);
  var outs = document.getElementById("outputs");
  if (data.outputs.length) {
    outs.appendChild(document.createTextNode("Files of this run: "));
    data.outputs.forEach(function (f, i) {
      var a = html("a", f, outs); a.href = f;
      if (i + 1 < data.outputs.length) outs.appendChild(document.createTextNode(", "));
    });
  }

  // ---------- plots ----------
  function ticks(lo, hi, n) {
    var st = Math.pow(10, Math.floor(Math.log10((hi - lo) / n)));
    var r = (hi - lo) / n / st;
    st *= r > 5 ? 10 : r > 2 ? 5 : r > 1 ? 2 : 1;
    var out = [];
    for (var v = Math.ceil(lo / st) * st; v <= hi + 1e-9 * st; v += st) out.push(Math.abs(v) < 1e-12 * st ? 0 : v);
    return out;
  }
  function fmt(v) {
    var a = Math.abs(v);
    if (a === 0) return "0";
    if (a >= 1e4 || a < 1e-3) return v.toExponential(2);
    return parseFloat(v.toPrecision(4)).toString();
  }
  var plotsEl = document.getElementById("plots");
  var T0 = fr.t[0], T1 = fr.t[nf - 1] > T0 ? fr.t[nf - 1] : T0 + 1;
  data.plots.forEach(function (p) {
    var box = html("div", null, plotsEl, "plot" + (p.broken.length ? " broken" : ""));
    box.id = "plot-" + p.id;
    html("h2", p.title + (p.unit && p.unit !== "1" ? " [" + p.unit + "]" : ""), box);
    var PW = 560, PH = 210, L = 62, R = 10, TP = 8, B = 30;
    var s = el("svg", { width: PW, height: PH, viewBox: "0 0 " + PW + " " + PH }, box);
    var tipEl = html("div", null, box, "tip");
    var lo = Infinity, hi = -Infinity;
    p.curves.forEach(function (c) { c.y.forEach(function (v) { if (v < lo) lo = v; if (v > hi) hi = v; }); });
    p.limits.forEach(function (l) { if (l.value < lo) lo = l.value; if (l.value > hi) hi = l.value; });
    if (!isFinite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { hi += 0.5 * Math.max(1e-6, Math.abs(hi)); lo -= 0.5 * Math.max(1e-6, Math.abs(lo)); }
    var pad = 0.06 * (hi - lo); lo -= pad; hi += pad;
    function X(t) { return L + (t - T0) / (T1 - T0) * (PW - L - R); }
    function Y(v) { return TP + (hi - v) / (hi - lo) * (PH - TP - B); }
    if (p.window_from !== null && p.window_from < T1) {
      el("rect", { x: X(p.window_from), y: TP, width: Math.max(0, X(T1) - X(p.window_from)), height: PH - TP - B, fill: "#dde8f7", "fill-opacity": 0.6 }, s);
      el("text", { x: X(p.window_from) + 4, y: TP + 12 }, s).textContent = "settle window";
    }
    ticks(lo, hi, 4).forEach(function (v) {
      el("line", { x1: L, x2: PW - R, y1: Y(v), y2: Y(v), stroke: "#eee" }, s);
      el("text", { x: L - 4, y: Y(v) + 4, "text-anchor": "end" }, s).textContent = fmt(v);
    });
    ticks(T0, T1, 8).forEach(function (t) {
      el("line", { x1: X(t), x2: X(t), y1: TP, y2: PH - B, stroke: "#f2f2f2" }, s);
      el("text", { x: X(t), y: PH - B + 14, "text-anchor": "middle" }, s).textContent = fmt(t);
    });
    el("text", { x: PW - R, y: PH - 3, "text-anchor": "end" }, s).textContent = "t [s]";
    el("rect", { x: L, y: TP, width: PW - L - R, height: PH - TP - B, fill: "none", stroke: "#bbb" }, s);
    p.limits.forEach(function (l) {
      el("line", { x1: L, x2: PW - R, y1: Y(l.value), y2: Y(l.value), stroke: BAD, "stroke-width": 1.2, "stroke-dasharray": "6 4", "class": "limit" }, s);
      el("text", { x: PW - R - 4, y: Y(l.value) + (l.upper ? -4 : 12), "text-anchor": "end", fill: BAD }, s).textContent = l.label;
    });
    p.curves.forEach(function (c, i) {
      var col = PALETTE[i % PALETTE.length];
      var pts = c.t.map(function (t, k) { return X(t).toFixed(1) + "," + Y(c.y[k]).toFixed(1); }).join(" ");
      el("polyline", { points: pts, fill: "none", stroke: col, "stroke-width": 1.5, "class": "curve" }, s);
      var mine = p.limits.filter(function (l) { return l.curves.indexOf(i) >= 0; });
      c.t.forEach(function (t, k) {
        var v = c.y[k];
        var bad = mine.some(function (l) { return l.upper ? v > l.value : v < l.value; });
        if (bad) el("circle", { cx: X(t), cy: Y(v), r: 2.2, fill: BAD, "class": "broken-point" }, s);
      });
    });
    var lg = html("div", null, box);
    lg.style.fontSize = "0.8em";
    p.curves.forEach(function (c, i) {
      var sp = html("span", null, lg); sp.style.marginRight = "1em";
      var ii = html("i", null, sp); ii.style.display = "inline-block"; ii.style.width = "1.4em"; ii.style.borderTop = "3px solid " + PALETTE[i % PALETTE.length]; ii.style.verticalAlign = "middle"; ii.style.marginRight = "0.3em";
      sp.appendChild(document.createTextNode(c.label));
    });
    if (p.broken.length) { var bl = html("div", p.broken.join("; "), box, "fail"); bl.style.fontSize = "0.8em"; }
    var cur = el("line", { y1: TP, y2: PH - B, stroke: "#222", "stroke-width": 1, "class": "cursor" }, s);
    cursors.push(function (t) { cur.setAttribute("x1", X(t)); cur.setAttribute("x2", X(t)); });
    function nearest(c, t) {
      var lo2 = 0, hi2 = c.t.length - 1;
      if (hi2 < 0 || t < c.t[0] - 1e-9 || t > c.t[hi2] + 1e-9) return null;
      while (hi2 - lo2 > 1) { var mid = (lo2 + hi2) >> 1; if (c.t[mid] <= t) lo2 = mid; else hi2 = mid; }
      return Math.abs(c.t[lo2] - t) <= Math.abs(c.t[hi2] - t) ? lo2 : hi2;
    }
    function tAt(ev) {
      var r = s.getBoundingClientRect();
      return T0 + (ev.clientX - r.left - L) / (PW - L - R) * (T1 - T0);
    }
    s.addEventListener("mousemove", function (ev) {
      var t = tAt(ev);
      if (t < T0 || t > T1) { tipEl.style.display = "none"; return; }
      var lines = ["t = " + t.toFixed(2) + " s"];
      p.curves.forEach(function (c) { var k = nearest(c, t); if (k !== null) lines.push(c.label + ": " + fmt(c.y[k]) + (p.unit !== "1" ? " " + p.unit : "")); });
      tipEl.textContent = ""; lines.forEach(function (x) { html("div", x, tipEl); });
      tipEl.style.display = "block";
      var r = box.getBoundingClientRect(), sr = s.getBoundingClientRect();
      tipEl.style.left = Math.min(ev.clientX - r.left + 12, r.width - 200) + "px";
      tipEl.style.top = (sr.top - r.top + 10) + "px";
    });
    s.addEventListener("mouseleave", function () { tipEl.style.display = "none"; });
    s.addEventListener("click", function (ev) { pause(); setTime(tAt(ev)); });
  });

  document.addEventListener("keydown", function (ev) {
    if (ev.target === magEl) return;
    if (ev.key === " ") { ev.preventDefault(); if (state.playing) pause(); else play(); }
  });
  setFrame(0);
  window.boomplan = { data: data, geometry: geometry, toPx: toPx, setFrame: setFrame, setTime: setTime, state: state, play: play, pause: pause };
})();
