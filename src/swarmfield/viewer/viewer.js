// swarmfield viewer: replays one run drawn on 2D canvases. No dependencies, no network.
// The data (id "sf-data") is written by swarmfield.viewer.payload; see its docstring.
(function () {
  "use strict";

  var D = JSON.parse(document.getElementById("sf-data").textContent);
  var T = D.t, F = T.length, N = D.ids.length;
  var PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
    "#7f7f7f", "#bcbd22", "#17becf", "#d62728"];
  var LOST = "#d62728";

  function decode(b64, Type) {
    var s = atob(b64), n = s.length, u = new Uint8Array(n);
    for (var i = 0; i < n; i++) u[i] = s.charCodeAt(i);
    return new Type(u.buffer);
  }
  var X = decode(D.arrays.x, Float32Array), Y = decode(D.arrays.y, Float32Array);
  var Z = D.arrays.z ? decode(D.arrays.z, Float32Array) : null;
  var H = decode(D.arrays.heading, Int16Array), S = decode(D.arrays.speed, Uint16Array);
  var ST = decode(D.arrays.state, Uint8Array);
  var ABSENT = 0, ALIVE = 1, LOSTST = 2;
  var groupOf = D.group_of || null;
  var t0 = F ? T[0] : 0, t1 = F ? T[F - 1] : 0;
  var trailIdx = [];
  (function () {
    var m = Math.min(N, D.max_trails);
    for (var j = 0; j < m; j++) trailIdx.push(m === N ? j : Math.round(j * (N - 1) / Math.max(m - 1, 1)));
  })();

  var state = { t: t0, playing: false, speed: 1, trails: true, selected: -1, hover: -1,
    last: null, cur: null };

  // -- the robots at time t: interpolated between the frames around it -----------------------
  function bracket(t) {
    if (F <= 1 || t <= T[0]) return [0, 0];
    if (t >= T[F - 1]) return [F - 1, 0];
    var lo = 0, hi = F - 1;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (T[mid] <= t) lo = mid; else hi = mid; }
    var a = (t - T[lo]) / (T[lo + 1] - T[lo]);
    return [lo, a];
  }
  function angleLerp(h0, h1, a) {
    var d = h1 - h0;
    while (d > Math.PI) d -= 2 * Math.PI;
    while (d < -Math.PI) d += 2 * Math.PI;
    return h0 + a * d;
  }
  function robotsAt(t) {
    var b = bracket(t), k = b[0], a = b[1];
    var k1 = a > 0 ? k + 1 : k;
    var o = { k: k, a: a, x: new Float64Array(N), y: new Float64Array(N),
      z: Z ? new Float64Array(N) : null, h: new Float64Array(N), v: new Float64Array(N),
      st: new Uint8Array(N) };
    for (var i = 0; i < N; i++) {
      var p = k * N + i, q = k1 * N + i, s0 = ST[p], s1 = ST[q];
      var both = a > 0 && s0 !== ABSENT && s0 === s1;
      var use = s0 !== ABSENT ? p : q;
      // Nearest frame where the robot changes state (lost, added) between the two.
      if (!both && a >= 0.5 && s1 !== ABSENT) use = q;
      o.st[i] = ST[use];
      if (both) {
        o.x[i] = X[p] + a * (X[q] - X[p]);
        o.y[i] = Y[p] + a * (Y[q] - Y[p]);
        if (Z) o.z[i] = Z[p] + a * (Z[q] - Z[p]);
        o.h[i] = angleLerp(H[p] * D.heading_scale, H[q] * D.heading_scale, a);
        o.v[i] = (S[p] + a * (S[q] - S[p])) * D.speed_scale;
      } else {
        o.x[i] = X[use]; o.y[i] = Y[use];
        if (Z) o.z[i] = Z[use];
        o.h[i] = H[use] * D.heading_scale;
        o.v[i] = S[use] * D.speed_scale;
      }
    }
    return o;
  }
  function refAt(t) {
    var b = bracket(t), k = b[0], a = b[1], k1 = a > 0 ? k + 1 : k;
    function lerp(u, w) {
      if (u === null || u === undefined) return w;
      if (w === null || w === undefined) return u;
      return u + a * (w - u);
    }
    var c0 = D.center[k], c1 = D.center[k1];
    var c = c0.map(function (v, j) { return lerp(v, c1[j]); });
    var h = angleLerp(D.center_heading[k] || 0, D.center_heading[k1] || 0, a);
    var near = a < 0.5 ? k : k1;
    var at = D.attract[near], band = D.band[near];
    var shape = D.band_u ? { u: D.band_u[near], w: D.band_w[near], c: D.band_c[near] } : null;
    return { c: c, h: h, attract: at, band: band, shape: shape };
  }

  // -- drawing -------------------------------------------------------------------------------
  var topCv = document.getElementById("sf-top"), sideCv = document.getElementById("sf-side");
  var chartCv = document.getElementById("sf-chart");
  var views = [{ cv: topCv, a: 0, b: 1, main: true }];
  if (D.is3d) {
    document.getElementById("sf-side-fig").hidden = false;
    views.push({ cv: sideCv, a: 0, b: 2, main: false });
  }
  document.getElementById("sf-top-label").textContent = D.is3d ? "top (x, y):" : "";

  function fit(view) {
    var cv = view.cv, r = window.devicePixelRatio || 1;
    var w = cv.clientWidth, h = cv.clientHeight;
    if (cv.width !== Math.round(w * r) || cv.height !== Math.round(h * r)) {
      cv.width = Math.round(w * r); cv.height = Math.round(h * r);
    }
    var e = D.extent, lo0 = e.x0, hi0 = e.x1;
    var lo1 = view.b === 1 ? e.y0 : e.z0, hi1 = view.b === 1 ? e.y1 : e.z1;
    var s = Math.min(w / (hi0 - lo0), h / (hi1 - lo1));
    view.s = s; view.r = r;
    view.ox = (w - s * (hi0 - lo0)) / 2 - s * lo0;
    view.oy = (h + s * (hi1 - lo1)) / 2 + s * lo1;
  }
  function sx(v, u) { return v.ox + v.s * u; }
  function sy(v, u) { return v.oy - v.s * u; }
  function coord(o, i, axis) { return axis === 0 ? o.x[i] : axis === 1 ? o.y[i] : o.z[i]; }
  function colorOf(i) { return PALETTE[(groupOf ? groupOf[i] : 0) % PALETTE.length]; }

  function drawView(v, o, ref) {
    var ctx = v.cv.getContext("2d");
    ctx.setTransform(v.r, 0, 0, v.r, 0, 0);
    ctx.clearRect(0, 0, v.cv.width, v.cv.height);
    var a = v.a, b = v.b;
    grid(ctx, v);
    // obstacles
    ctx.fillStyle = "rgba(110,110,110,0.7)";
    D.obstacles.forEach(function (ob) {
      var dim = ob.length - 1;
      if (b >= dim) return;
      ctx.beginPath();
      ctx.arc(sx(v, ob[a]), sy(v, ob[b]), Math.max(ob[dim] * v.s, 1), 0, 2 * Math.PI);
      ctx.fill();
    });
    // the planned path and the centre's track
    ctx.lineWidth = 1;
    if (D.waypoints && D.waypoints[0].length > b) {
      ctx.strokeStyle = "#999"; ctx.setLineDash([6, 3, 1, 3]);
      ctx.beginPath();
      D.waypoints.forEach(function (p, j) {
        if (j) ctx.lineTo(sx(v, p[a]), sy(v, p[b])); else ctx.moveTo(sx(v, p[a]), sy(v, p[b]));
      });
      ctx.stroke();
    }
    if (D.center[0].length > b) {
      ctx.strokeStyle = "#666"; ctx.setLineDash([4, 3]);
      ctx.beginPath();
      for (var f = 0; f < F; f++) {
        var c = D.center[f];
        if (f) ctx.lineTo(sx(v, c[a]), sy(v, c[b])); else ctx.moveTo(sx(v, c[a]), sy(v, c[b]));
      }
      ctx.stroke();
    }
    ctx.setLineDash([]);
    // trails: the recorded frames of the last few seconds, then the current position
    if (state.trails && v.main) {
      var k0 = bracket(state.t - D.trail_s)[0];
      ctx.lineWidth = N > 1000 ? 0.5 : 1;
      ctx.globalAlpha = 0.4;
      var byColor = {};
      trailIdx.forEach(function (i) { (byColor[colorOf(i)] = byColor[colorOf(i)] || []).push(i); });
      Object.keys(byColor).forEach(function (col) {
        ctx.strokeStyle = col;
        ctx.beginPath();
        byColor[col].forEach(function (i) {
          var pen = false;
          for (var f = k0; f <= o.k; f++) {
            var p = f * N + i;
            if (ST[p] !== ALIVE || T[f] < state.t - D.trail_s) { pen = false; continue; }
            var px = sx(v, X[p]), py = sy(v, Y[p]);
            if (pen) ctx.lineTo(px, py); else ctx.moveTo(px, py);
            pen = true;
          }
          if (pen && o.st[i] === ALIVE) ctx.lineTo(sx(v, coord(o, i, a)), sy(v, coord(o, i, b)));
        });
        ctx.stroke();
      });
      ctx.globalAlpha = 1;
    }
    // robots: a triangle along the heading (top view), a dot (side view); lost robots: ×
    var size = Math.max(3, Math.min(10, 11 - 2 * Math.log10(Math.max(N, 1))));
    var groups = {};
    for (var i = 0; i < N; i++) {
      if (o.st[i] === ALIVE) (groups[colorOf(i)] = groups[colorOf(i)] || []).push(i);
    }
    Object.keys(groups).forEach(function (col) {
      ctx.fillStyle = col;
      ctx.beginPath();
      groups[col].forEach(function (i) {
        var px = sx(v, coord(o, i, a)), py = sy(v, coord(o, i, b));
        if (v.main) {
          var c = Math.cos(o.h[i]), s = -Math.sin(o.h[i]);  // screen y points down
          var g = [[1.067, 0], [-0.533, 0.55], [-0.533, -0.55]];
          for (var j = 0; j < 3; j++) {
            var gx = g[j][0] * size, gy = g[j][1] * size;
            var qx = px + c * gx - s * gy, qy = py + s * gx + c * gy;
            if (j) ctx.lineTo(qx, qy); else ctx.moveTo(qx, qy);
          }
          ctx.closePath();
        } else {
          ctx.moveTo(px + size / 2, py);
          ctx.arc(px, py, size / 2, 0, 2 * Math.PI);
        }
      });
      ctx.fill();
    });
    ctx.strokeStyle = LOST; ctx.lineWidth = 1.5;
    ctx.beginPath();
    for (i = 0; i < N; i++) {
      if (o.st[i] !== LOSTST) continue;
      var lx = sx(v, coord(o, i, a)), ly = sy(v, coord(o, i, b)), d = 3.5;
      ctx.moveTo(lx - d, ly - d); ctx.lineTo(lx + d, ly + d);
      ctx.moveTo(lx - d, ly + d); ctx.lineTo(lx + d, ly - d);
    }
    ctx.stroke();
    // the band, the centre and the attractive point
    if (ref.shape) {
      bandCurve(ctx, v, ref);
    } else if (v.main && ref.band && ref.band[0] && ref.band[1]) {
      ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.setLineDash([2, 3]);
      ctx.beginPath();
      ctx.ellipse(sx(v, ref.c[0]), sy(v, ref.c[1]), ref.band[0] * v.s, ref.band[1] * v.s,
        -ref.h, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.setLineDash([]);
    }
    if (ref.c.length > b) {
      var cx = sx(v, ref.c[a]), cy = sy(v, ref.c[b]);
      ctx.strokeStyle = "#000"; ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(cx - 7, cy); ctx.lineTo(cx + 7, cy); ctx.moveTo(cx, cy - 7); ctx.lineTo(cx, cy + 7);
      ctx.stroke();
    }
    if (v.main && ref.attract && ref.attract[0] !== null && ref.attract[1] !== null) {
      star(ctx, sx(v, ref.attract[0]), sy(v, ref.attract[1]), 7, "#2ca02c");
    }
    var sel = state.selected >= 0 ? state.selected : state.hover;
    if (sel >= 0 && o.st[sel] !== ABSENT) {
      ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.arc(sx(v, coord(o, sel, a)), sy(v, coord(o, sel, b)), size + 4, 0, 2 * Math.PI);
      ctx.stroke();
    }
    if (v.main) {
      ctx.fillStyle = "#222"; ctx.font = "12px ui-monospace, monospace";
      ctx.fillText("t = " + state.t.toFixed(1) + " s", 30, 16);
    }
  }
  // A 3D band: centre + R(heading)(u cos s + w sin s) on the view's axes; a shell seen from
  // the side is its outline (horizontal extent along the view's axis, height c).
  function bandCurve(ctx, v, ref) {
    var u = ref.shape.u, w = ref.shape.w, hc = ref.shape.c;
    if (!u || !w || u[0] === null || w[0] === null) return;
    var ch = Math.cos(ref.h), sh = Math.sin(ref.h);
    function turn(p) { return [ch * p[0] - sh * p[1], sh * p[0] + ch * p[1], p[2]]; }
    var ru = turn(u), rw = turn(w), c = [ref.c[0], ref.c[1], ref.c.length > 2 ? ref.c[2] : 0];
    if (Math.hypot(ru[0], ru[1], ru[2]) === 0 || Math.hypot(rw[0], rw[1], rw[2]) === 0) return;
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.setLineDash([2, 3]);
    ctx.beginPath();
    var n = 96, side = hc !== null && hc !== undefined && (v.a === 2 || v.b === 2);
    var horiz = v.b === 2 ? v.a : v.b, ext = Math.hypot(ru[horiz], rw[horiz]);
    for (var i = 0; i <= n; i++) {
      var s = 2 * Math.PI * i / n, cs = Math.cos(s), sn = Math.sin(s), p;
      if (side) {
        p = c.slice(); p[horiz] = c[horiz] + ext * cs; p[2] = c[2] + hc * sn;
      } else {
        p = [0, 1, 2].map(function (j) { return c[j] + ru[j] * cs + rw[j] * sn; });
      }
      var px = sx(v, p[v.a]), py = sy(v, p[v.b]);
      if (i) ctx.lineTo(px, py); else ctx.moveTo(px, py);
    }
    ctx.stroke();
    ctx.setLineDash([]);
  }
  // a light grid every "nice" number of feet, labelled along the bottom and the left
  function grid(ctx, v) {
    var w = v.cv.clientWidth, h = v.cv.clientHeight;
    var span = Math.max(w, h) / v.s, raw = span / 8, p = Math.pow(10, Math.floor(Math.log10(raw)));
    var step = [1, 2, 5, 10].map(function (m) { return m * p; }).filter(function (u) { return u >= raw; })[0];
    ctx.strokeStyle = "#eee"; ctx.fillStyle = "#999"; ctx.lineWidth = 1;
    ctx.font = "10px system-ui, sans-serif";
    var u0 = (0 - v.ox) / v.s, u1 = (w - v.ox) / v.s, w0 = (v.oy - h) / v.s, w1 = v.oy / v.s;
    ctx.beginPath();
    for (var u = Math.ceil(u0 / step) * step; u <= u1; u += step) {
      ctx.moveTo(sx(v, u), 0); ctx.lineTo(sx(v, u), h);
    }
    for (var z = Math.ceil(w0 / step) * step; z <= w1; z += step) {
      ctx.moveTo(0, sy(v, z)); ctx.lineTo(w, sy(v, z));
    }
    ctx.stroke();
    for (u = Math.ceil(u0 / step) * step; u <= u1; u += step) ctx.fillText(label(u), sx(v, u) + 2, h - 4);
    for (z = Math.ceil(w0 / step) * step; z <= w1; z += step) ctx.fillText(label(z), 2, sy(v, z) - 2);
    ctx.fillText(v.b === 1 ? "x, y (ft)" : "x, z (ft)", w - 56, 14);
    function label(q) { return String(+(Math.round(q / step) * step).toPrecision(6)); }
  }
  function star(ctx, x, y, r, col) {
    ctx.fillStyle = col;
    ctx.beginPath();
    for (var j = 0; j < 10; j++) {
      var rr = j % 2 ? r * 0.45 : r, ang = -Math.PI / 2 + j * Math.PI / 5;
      var px = x + rr * Math.cos(ang), py = y + rr * Math.sin(ang);
      if (j) ctx.lineTo(px, py); else ctx.moveTo(px, py);
    }
    ctx.closePath();
    ctx.fill();
  }

  // -- the metrics under the view ----------------------------------------------------------
  var seriesKeys = Object.keys(D.series || {});
  var chartLayout = null;
  function drawChart() {
    var r = window.devicePixelRatio || 1, w = chartCv.clientWidth, h = chartCv.clientHeight;
    if (chartCv.width !== Math.round(w * r) || chartCv.height !== Math.round(h * r)) {
      chartCv.width = Math.round(w * r); chartCv.height = Math.round(h * r);
    }
    var ctx = chartCv.getContext("2d");
    ctx.setTransform(r, 0, 0, r, 0, 0);
    ctx.clearRect(0, 0, w, h);
    var left = 190, right = 12, n = Math.max(seriesKeys.length, 1), rowH = h / n;
    chartLayout = { left: left, right: w - right };
    function tx(t) { return left + (t - t0) / Math.max(t1 - t0, 1e-9) * (w - right - left); }
    ctx.font = "11px system-ui, sans-serif";
    seriesKeys.forEach(function (key, row) {
      var s = D.series[key], vals = s.v, lo = Infinity, hi = -Infinity;
      vals.forEach(function (u) { if (u !== null) { lo = Math.min(lo, u); hi = Math.max(hi, u); } });
      var top = row * rowH + 4, bot = (row + 1) * rowH - 4;
      ctx.fillStyle = "#444";
      ctx.fillText(s.label + (s.unit ? " (" + s.unit + ")" : ""), 4, top + 10);
      if (!isFinite(lo)) return;
      ctx.fillStyle = "#888";
      ctx.fillText(hi - lo < 1e-12 ? fmt(hi) : fmt(lo) + " to " + fmt(hi), 4, top + 24);
      if (hi - lo < 1e-12) { hi += 0.5; lo -= 0.5; }
      ctx.strokeStyle = "#eee"; ctx.lineWidth = 1;
      ctx.strokeRect(left, top, w - right - left, bot - top);
      ctx.strokeStyle = PALETTE[row % PALETTE.length]; ctx.lineWidth = 1.3;
      ctx.beginPath();
      var pen = false;
      for (var f = 0; f < F; f++) {
        var u = vals[f];
        if (u === null) { pen = false; continue; }
        var py = bot - (u - lo) / (hi - lo) * (bot - top);
        if (pen) ctx.lineTo(tx(T[f]), py); else ctx.moveTo(tx(T[f]), py);
        pen = true;
      }
      ctx.stroke();
    });
    ctx.strokeStyle = LOST; ctx.lineWidth = 1;
    D.events.forEach(function (ev) {
      ctx.beginPath(); ctx.moveTo(tx(ev[0]), 0); ctx.lineTo(tx(ev[0]), h); ctx.stroke();
    });
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(tx(state.t), 0); ctx.lineTo(tx(state.t), h); ctx.stroke();
  }
  function fmt(u) {
    var a = Math.abs(u);
    if (Number.isInteger(u) && a < 1e9) return String(u);
    return a >= 1000 || (a < 0.01 && a > 0) ? u.toExponential(2) : u.toFixed(a >= 100 ? 0 : 2);
  }

  // -- controls ------------------------------------------------------------------------------
  var slider = document.getElementById("sf-slider"), playBtn = document.getElementById("sf-play");
  var clock = document.getElementById("sf-clock"), speedSel = document.getElementById("sf-speed");
  var tip = document.getElementById("sf-tip"), selBox = document.getElementById("sf-selected");
  slider.min = t0; slider.max = t1; slider.value = t0;
  var speeds = [0.25, 0.5, 1, 2, 4, 8, 16, 32, 64];
  speeds.forEach(function (x) {
    var opt = document.createElement("option");
    opt.value = x; opt.textContent = x + "×";
    speedSel.appendChild(opt);
  });
  state.speed = speeds.filter(function (x) { return x >= (t1 - t0) / 30; })[0] || 64;
  if (state.speed < 1) state.speed = 1;
  speedSel.value = state.speed;
  var evBox = document.getElementById("sf-events");
  D.events.forEach(function (ev) {
    var m = document.createElement("span");
    m.style.left = (100 * (ev[0] - t0) / Math.max(t1 - t0, 1e-9)) + "%";
    m.title = "t = " + ev[0] + " s: " + ev[1];
    m.addEventListener("click", function () { seek(ev[0]); });
    evBox.appendChild(m);
  });
  document.getElementById("sf-title").textContent = D.name;
  var info = D.total_robots + " robots, " + D.recorded_frames + " recorded frames, " +
    (t1 - t0).toFixed(1) + " s" + (D.is3d ? ", 3D" : "") +
    (D.groups && D.groups.length ? ", groups: " + D.groups.join(", ") : "");
  document.getElementById("sf-info").textContent = info;
  var note = [];
  if (D.frames < D.recorded_frames) note.push("showing " + D.frames + " of " + D.recorded_frames + " frames");
  if (D.robots < D.total_robots) note.push(D.robots + " of " + D.total_robots + " robots");
  note.push("positions between frames are interpolated");
  document.getElementById("sf-note").textContent = note.join("; ") + ".";
  var mBox = document.getElementById("sf-metrics");
  Object.keys(D.metrics || {}).forEach(function (k) {
    var div = document.createElement("div"), dt = document.createElement("dt"), dd = document.createElement("dd");
    dt.textContent = k; dd.textContent = fmt(D.metrics[k]);
    div.appendChild(dt); div.appendChild(dd); mBox.appendChild(div);
  });

  function describe(i, o) {
    var g = D.groups && D.groups.length ? D.groups[groupOf[i]] : "—";
    var st = o.st[i] === LOSTST ? "lost" : o.st[i] === ALIVE ? "alive" : "absent";
    var pos = "(" + o.x[i].toFixed(2) + ", " + o.y[i].toFixed(2) + (Z ? ", " + o.z[i].toFixed(2) : "") + ") ft";
    var deg = ((o.h[i] * 180 / Math.PI) % 360 + 360) % 360;
    return "robot " + D.ids[i] + "  group " + g + "  " + st + "\nspeed " + o.v[i].toFixed(2) +
      " ft/s  heading " + deg.toFixed(1) + "°\n" + pos;
  }

  function render() {
    var o = robotsAt(state.t), ref = refAt(state.t);
    state.cur = o;
    views.forEach(function (v) { fit(v); drawView(v, o, ref); });
    drawChart();
    slider.value = state.t;
    clock.textContent = "t = " + state.t.toFixed(2) + " / " + t1.toFixed(1) + " s";
    playBtn.textContent = state.playing ? "pause" : "play";
    if (state.selected >= 0) selBox.textContent = describe(state.selected, o).replace(/\n/g, "  ·  ");
    else selBox.textContent = "";
  }

  function tick(ts) {
    if (!state.playing) { state.last = null; return; }
    if (state.last !== null) {
      state.t = Math.min(t1, state.t + (ts - state.last) / 1000 * state.speed);
      if (state.t >= t1) state.playing = false;
    }
    state.last = ts;
    render();
    if (state.playing) requestAnimationFrame(tick);
  }
  function play() {
    if (state.playing) return;
    if (state.t >= t1) state.t = t0;
    state.playing = true; state.last = null;
    render();
    requestAnimationFrame(tick);
  }
  function pause() { state.playing = false; render(); }
  function seek(t) {
    t = Number(t);
    if (!isFinite(t)) throw new Error("seek: t must be a number of seconds");
    state.t = Math.max(t0, Math.min(t1, t));
    render();
  }

  playBtn.addEventListener("click", function () { if (state.playing) pause(); else play(); });
  slider.addEventListener("input", function () { seek(slider.value); });
  speedSel.addEventListener("change", function () { state.speed = Number(speedSel.value); });
  document.getElementById("sf-trails").addEventListener("change", function (e) {
    state.trails = e.target.checked; render();
  });
  document.addEventListener("keydown", function (e) {
    if (e.target && e.target.tagName === "SELECT") return;
    if (e.code === "Space") { e.preventDefault(); if (state.playing) pause(); else play(); }
  });
  function nearestRobot(v, ev) {
    var rect = v.cv.getBoundingClientRect(), mx = ev.clientX - rect.left, my = ev.clientY - rect.top;
    var o = state.cur, best = -1, bd = 100;
    for (var i = 0; i < N; i++) {
      if (o.st[i] === ABSENT) continue;
      var dx = sx(v, coord(o, i, v.a)) - mx, dy = sy(v, coord(o, i, v.b)) - my, d = dx * dx + dy * dy;
      if (d < bd) { bd = d; best = i; }
    }
    return { i: best, mx: mx + v.cv.offsetLeft, my: my + v.cv.offsetTop };
  }
  views.forEach(function (v) {
    v.cv.addEventListener("mousemove", function (ev) {
      var hit = nearestRobot(v, ev);
      if (hit.i !== state.hover) { state.hover = hit.i; if (!state.playing) render(); }
      if (hit.i >= 0) {
        tip.hidden = false;
        tip.textContent = describe(hit.i, state.cur);
        tip.style.left = (hit.mx + 14) + "px"; tip.style.top = (hit.my + 14) + "px";
      } else tip.hidden = true;
    });
    v.cv.addEventListener("mouseleave", function () { tip.hidden = true; state.hover = -1; if (!state.playing) render(); });
    v.cv.addEventListener("click", function (ev) { state.selected = nearestRobot(v, ev).i; render(); });
  });
  chartCv.addEventListener("click", function (ev) {
    if (!chartLayout) return;
    var rect = chartCv.getBoundingClientRect(), mx = ev.clientX - rect.left;
    var f = (mx - chartLayout.left) / Math.max(chartLayout.right - chartLayout.left, 1);
    seek(t0 + Math.max(0, Math.min(1, f)) * (t1 - t0));
  });
  window.addEventListener("resize", render);

  window.swarmfield = {
    play: play,
    pause: pause,
    seek: seek,
    time: function () { return state.t; },
    playing: function () { return state.playing; },
    setSpeed: function (x) { state.speed = Number(x); speedSel.value = x; },
    select: function (id) { state.selected = D.ids.indexOf(id); render(); },
    frame: function () {
      var o = state.cur || robotsAt(state.t), out = [];
      for (var i = 0; i < N; i++) {
        if (o.st[i] === ABSENT) continue;
        out.push(Z ? [D.ids[i], o.x[i], o.y[i], o.z[i]] : [D.ids[i], o.x[i], o.y[i]]);
      }
      return out;
    },
    times: function () { return T.slice(); },
    locate: function (id) {  // where robot id is drawn now on the top view (client px)
      var i = D.ids.indexOf(id), o = state.cur, v = views[0];
      if (i < 0 || o.st[i] === ABSENT) return null;
      var rect = v.cv.getBoundingClientRect();
      return { x: rect.left + sx(v, o.x[i]), y: rect.top + sy(v, o.y[i]) };
    },
    data: D
  };
  // A link may name the time to open at: viewer.html#t=30
  var m = /(?:^#|&)t=([0-9.eE+-]+)/.exec(window.location.hash || "");
  if (m && isFinite(Number(m[1]))) state.t = Math.max(t0, Math.min(t1, Number(m[1])));
  render();
})();
