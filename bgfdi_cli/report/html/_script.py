"""The HTML report's own script and style sheet (inlined in the page; no file is fetched).

The script swaps a finer zoom level into a wheel figure when its time axis is zoomed or panned
(plotly's ``plotly_relayout`` event): it picks the coarsest level of the ``bgfdi-levels``
document with at least :data:`TARGET_BINS` bins in the visible range (else a raw window that
covers the range, else the finest level), cuts the bins from one visible width before to one
after the range, decodes their base64 arrays (once per level, kept), and restyles the envelope
and residual traces (``meta.series``, ``meta.role``). A reset of the axis (double-click,
autorange) brings the overview back. The figure's ``data-level`` and ``data-k`` attributes and
its caption say which level is drawn; ``window.bgfdiDrawn`` holds the time each figure was
first drawn (``performance.now()``, ms from the start of navigation: when its ``Plotly.newPlot``
promise resolves, right after plotly's first ``plotly_afterplot``). The figures are drawn through
:data:`PLOT_JS`'s queue, which comes first on the page.
"""

from __future__ import annotations

#: bins a zoomed view shows at least (about one per pixel column of the plot)
TARGET_BINS = 1000

#: ``bgfdiPlot(id, data, layout, config[, after])``: queue a figure to be drawn. The figures are
#: drawn one at a time, the browser free to paint and scroll between two, those near the viewport
#: first (an IntersectionObserver half a viewport ahead). With ``window.bgfdiLazy`` set (the
#: diagnosis report) a figure is drawn only once it comes near the viewport, so opening the page
#: draws the figures of the first screen only; otherwise all are drawn, the others in page order.
#: When one is drawn, ``window.bgfdiDrawn[id]`` records when (``performance.now()``), a
#: performance mark ``bgfdi-drawn:<id>`` is set and ``after(gd)`` runs. The first screen is the
#: page's figures that intersect the viewport when the first one is queued (the text above them is
#: parsed by then): when the last of them is drawn (when there is none: when the page is parsed),
#: ``window.bgfdiFirstScreen`` records when and the mark ``bgfdi-first-screen`` is set.
PLOT_JS = r"""
(function () {
  "use strict";
  window.bgfdiDrawn = window.bgfdiDrawn || {};
  var lazy = !!window.bgfdiLazy && "IntersectionObserver" in window;
  var pending = [], busy = false, near = {}, screen = null, waiting = 0;
  var io = "IntersectionObserver" in window ? new IntersectionObserver(function (entries) {
    entries.forEach(function (e) { if (e.isIntersecting) near[e.target.id] = true; });
    next();
  }, {rootMargin: "50% 0px"}) : null;
  function firstScreen() {
    if (window.bgfdiFirstScreen === undefined && waiting === 0) {
      window.bgfdiFirstScreen = performance.now();
      performance.mark("bgfdi-first-screen");
    }
  }
  function initScreen() {  // the page's figures (already parsed) that intersect the viewport
    screen = {};
    var h = window.innerHeight;
    document.querySelectorAll(".plotly-graph-div").forEach(function (el) {
      var r = el.getBoundingClientRect();
      if (r.height > 0 && r.bottom > 0 && r.top < h) { screen[el.id] = true; waiting++; }
    });
    if (waiting) return;
    if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", firstScreen);
    else firstScreen();
  }
  function next() {
    if (busy || !pending.length) return;
    var k = lazy ? -1 : 0;
    for (var i = 0; i < pending.length; i++) if (near[pending[i].id]) { k = i; break; }
    if (k < 0) return;  // lazy: none near the viewport yet
    var job = pending.splice(k, 1)[0];
    busy = true;
    if (io) io.unobserve(job.el);
    Plotly.newPlot(job.el, job.data, job.layout, job.config).then(function () {
      window.bgfdiDrawn[job.id] = performance.now();
      performance.mark("bgfdi-drawn:" + job.id);
      if (screen[job.id]) { delete screen[job.id]; waiting--; firstScreen(); }
      if (job.after) job.after(job.el);
    }).finally(function () { busy = false; setTimeout(next, 0); });
  }
  window.bgfdiPlot = function (id, data, layout, config, after) {
    var el = document.getElementById(id), r = el.getBoundingClientRect(), h = window.innerHeight;
    if (screen === null) initScreen();
    if (r.bottom > -0.5 * h && r.top < 1.5 * h) near[id] = true;  // as the observer will say
    pending.push({id: id, el: el, data: data, layout: layout, config: config, after: after});
    if (io) io.observe(el);
    next();  // a figure near the viewport at once, before the parser reaches the rest of the page
  };
})();
"""

ZOOM_JS = r"""
(function () {
  "use strict";
  var TARGET = %(target)d;
  var doc = null;
  function levels() {
    if (doc === null) {
      var el = document.getElementById("bgfdi-levels");
      if (!el) return null;
      doc = JSON.parse(el.textContent);
    }
    return doc;
  }
  function decode(b64, Type) {
    var s = atob(b64), n = s.length, u = new Uint8Array(n);
    for (var i = 0; i < n; i++) u[i] = s.charCodeAt(i);
    return new Type(u.buffer);
  }
  function arr(lv, series, field) {
    lv.decoded = lv.decoded || {};
    var id = series + "/" + field;
    if (!(id in lv.decoded)) {
      lv.decoded[id] = field === "t" ? decode(lv.t, Float64Array) : decode(lv.series[series][field], Float32Array);
    }
    return lv.decoded[id];
  }
  function lowerBound(t, x) {
    var lo = 0, hi = t.length;
    while (lo < hi) { var mid = (lo + hi) >> 1; if (t[mid] < x) lo = mid + 1; else hi = mid; }
    return lo;
  }
  function choose(d, x0, x1) {
    var best = null;
    for (var i = 0; i < d.levels.length; i++) {
      var t = arr(d.levels[i], "", "t");
      best = {lv: d.levels[i], name: "level " + i};
      if (lowerBound(t, x1) - lowerBound(t, x0) >= TARGET) return best;
    }
    for (var j = 0; j < d.windows.length; j++) {
      var w = d.windows[j], tw = arr(w, "", "t");
      if (tw[0] <= x0 && x1 <= w.t_end) return {lv: w, name: "raw window " + j};
    }
    return best;
  }
  function cut(lv, x0, x1) {
    var t = arr(lv, "", "t"), n = t.length;
    var i0 = lowerBound(t, x0), i1 = lowerBound(t, x1), pad = Math.max(i1 - i0, 1);
    return {t: t, n: n, a: Math.max(0, i0 - pad - 1), b: Math.min(n, i1 + pad + 1)};
  }
  function traceXY(lv, s, series, role) {
    var t = s.t, a = s.a, m = s.b - s.a, x, y, i;
    if (role === "pos" || role === "neg") {
      var env = arr(lv, series, "a"), sign = role === "neg" ? -1 : 1;
      x = new Float64Array(m + 1); y = new Float32Array(m + 1);
      for (i = 0; i < m; i++) { x[i] = t[a + i]; y[i] = sign * env[a + i]; }
      x[m] = s.b < s.n ? t[s.b] : Math.max(lv.t_end, t[s.b - 1]);
      y[m] = y[m - 1];
      return [x, y];
    }
    var lo = arr(lv, series, "lo");
    if (lv.k === 1) return [t.slice(a, s.b), lo.slice(a, s.b)];
    var hi = arr(lv, series, "hi");
    x = new Float64Array(2 * m); y = new Float32Array(2 * m);
    for (i = 0; i < m; i++) {
      var tn = a + i + 1 < s.n ? t[a + i + 1] : lv.t_end;
      x[2 * i] = t[a + i]; x[2 * i + 1] = 0.5 * (t[a + i] + tn);
      y[2 * i] = lo[a + i]; y[2 * i + 1] = hi[a + i];
    }
    return [x, y];
  }
  function show(gd, name, k, bins) {
    gd.dataset.level = name;
    gd.dataset.k = String(k);
    gd.dataset.bins = String(bins);
    var cap = document.getElementById(gd.id + "-level");
    if (cap) cap.textContent = name + ": " + (k === 1 ? "every sample" : "min/max of " + k + " samples per bin") +
      ", " + bins + " bins drawn";
  }
  function swap(gd, x0, x1) {
    var d = levels();
    if (d === null) return;
    var c = x0 === null ? {lv: d.levels[0], name: "level 0"} : choose(d, x0, x1);
    if (!c) return;
    var s = x0 === null ? cut(c.lv, -Infinity, Infinity) : cut(c.lv, x0, x1);
    var xs = [], ys = [], idx = [];
    for (var i = 0; i < gd.data.length; i++) {
      var m = gd.data[i].meta;
      if (!m || m.role === "alarms" || !c.lv.series[m.series]) continue;
      var xy = traceXY(c.lv, s, m.series, m.role);
      xs.push(xy[0]); ys.push(xy[1]); idx.push(i);
    }
    if (idx.length) Plotly.restyle(gd, {x: xs, y: ys}, idx);
    show(gd, c.name, c.lv.k, s.b - s.a);
  }
  function onRelayout(gd, ev) {
    var x0 = null, x1 = null, reset = false;
    Object.keys(ev).forEach(function (key) {
      var m = /^xaxis[0-9]*\.(range|autorange)(\[([01])\])?$/.exec(key);
      if (!m) return;
      if (m[1] === "autorange") { if (ev[key]) reset = true; return; }
      if (m[3] === "0") x0 = +ev[key];
      else if (m[3] === "1") x1 = +ev[key];
      else { x0 = +ev[key][0]; x1 = +ev[key][1]; }
    });
    if (reset) { swap(gd, null, null); return; }
    if (x0 === null || x1 === null || !isFinite(x0) || !isFinite(x1)) return;
    swap(gd, Math.min(x0, x1), Math.max(x0, x1));
  }
  window.bgfdiZoom = {
    plot: function (id, data, layout, config, k0, bins0) {
      window.bgfdiPlot(id, data, layout, config, function (gd) {
        show(gd, "level 0", k0, bins0);
        gd.on("plotly_relayout", function (ev) { onRelayout(gd, ev); });
      });
    }
  };
})();
"""

STYLE = """
.warning { color: #b00020; }
body { font-family: Helvetica, Arial, sans-serif; margin: 0 24px 40px; color: #1a1a1a; }
nav { position: sticky; top: 0; background: #fff; padding: 6px 0; border-bottom: 1px solid #ddd; z-index: 10; }
nav a { margin-right: 14px; color: #1f4e9c; text-decoration: none; }
h1 { font-size: 22px; } h2 { font-size: 18px; margin-top: 28px; } h3 { font-size: 14px; }
.verdict { margin-left: 16px; padding: 2px 10px; border-radius: 4px; color: #fff; font-size: 18px; }
.verdict.fault { background: #d62728; } .verdict.healthy { background: #2ca02c; }
.conclusions li { margin: 4px 0; }
table { border-collapse: collapse; font-size: 13px; }
table.kv th { text-align: left; padding: 2px 12px 2px 0; vertical-align: top; color: #555; font-weight: normal; }
table.grid th, table.grid td { border: 1px solid #ddd; padding: 2px 8px; text-align: right; }
table.grid td:last-child { text-align: left; }
.cols { display: flex; gap: 40px; font-size: 13px; }
.level { font-size: 12px; color: #555; margin: 0; min-height: 15px; }
.plotly-graph-div:empty::before { content: "the figure is drawn when it comes into view"; color: #999; font-size: 12px; }
table.fsm th, table.fsm td { border: 1px solid #ddd; padding: 1px 6px; text-align: center; min-width: 18px; }
table.fsm th { font-weight: normal; } table.fsm tr th:first-child { text-align: left; }
table.fsm td.on { background: #c9d6ee; } table.fsm td.na { color: #999; background: #f3f3f3; }
table.fsm th.obs, table.fsm td.obs { box-shadow: inset 0 0 0 2px #d62728; }
table.fsm td.cand, table.fsm th.cand { background: #f7c6c7; font-weight: bold; }
table.fsm td.cand.on { background: #e8797b; color: #fff; }
.legend { font-size: 12px; } .sw { display: inline-block; min-width: 16px; text-align: center; border: 1px solid #ddd; }
.sw.on { background: #c9d6ee; } .sw.na { background: #f3f3f3; } .sw.cand { background: #f7c6c7; }
.sw.obs { box-shadow: inset 0 0 0 2px #d62728; }
"""
