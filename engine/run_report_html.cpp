/// @file
/// @brief The report page: a fixed template (style and script) with the two JSON files embedded;
/// the script draws everything in the browser, so the engine only copies data.
#include "engine/run_report_html.h"

#include "engine/atomic_file.h"
#include "engine/errors.h"

#include <nlohmann/json.hpp>

#include <fstream>
#include <sstream>

namespace rf {

namespace {

const char* const kHead = R"RFHTML(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>rangeflow run report</title>
<style>
body { font: 13px/1.4 system-ui, sans-serif; margin: 16px 24px; color: #222; background: #fff; }
h1 { font-size: 20px; margin: 0 0 4px; } h2 { font-size: 16px; margin: 22px 0 6px; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
th, td { padding: 2px 8px; border-bottom: 1px solid #eee; text-align: right; vertical-align: top; }
th { background: #f4f4f4; } td.l, th.l { text-align: left; }
.note { color: #666; } .bad { color: #b00; font-weight: 600; }
svg text { font: 11px system-ui, sans-serif; fill: #333; }
#tip { position: fixed; pointer-events: none; background: #fffbe6; border: 1px solid #aaa; padding: 4px 6px;
       white-space: pre; font: 12px ui-monospace, monospace; display: none; z-index: 9; max-width: 640px; }
button { margin-right: 6px; } button.on { font-weight: 700; }
.params { font: 11px ui-monospace, monospace; text-align: left; }
</style></head><body>
<h1 id="title">rangeflow run report</h1>
<div id="status"></div>
<pre id="errors" class="bad"></pre>
<h2>Timeline</h2>
<div class="note">One lane per node; inside it one row per thread lane, a bar where a job of the node ran (bars closer than the timeline's resolution are merged; paler = busy for part of the bar). Marks on the axis are phase changes.</div>
<div id="timeline"></div>
<h2>Memory</h2>
<div class="note">Accounted memory (what the budget holds for data), sampled over time, against the budget and its thresholds, stacked by the class it was reserved as: source (new data, up to the backpressure threshold), buffer (queued or held data, up to the spill threshold), work (a job's input and output while it runs, up to the budget) and bookkeeping (the engine's own, which it cannot refuse); below it the process's RSS against --memory. The dotted lines are the exact peaks from metrics.json (samples can miss a short peak).</div>
<div id="memory"></div>
<h2>Spill</h2>
<div class="note">Bytes written to the work directory's spill files and read back from them, cumulative.</div>
<div id="spill"></div>
<h2>Stages</h2>
<div class="note">Seconds are wall clock over the node's active span, never summed over streams: busy (at least one of its jobs ran) + waiting for a thread (it had runnable work, every thread was taken) + short of memory (a thread was free, but its job's working or read-back bytes did not fit the budget) + blocked (a source or replay held back: the graph already held the sources' share of the budget, backpressure) + starved (nothing to do until upstream sent more; a gathering node from its first member until its groups form) = active. Thread s sums its jobs over threads. Rates are per busy second.</div>
<div id="stages"></div>
<h2>Unit map</h2>
<div class="note">Units whose names end in grid coordinates (<code>name_i_j_k</code>), seen from above: one panel per k, one cell per non-empty unit. Hover for its figures per node.</div>
<div id="mapbar"></div>
<div id="unitmap"></div>
<h2>Reruns</h2>
<div id="reuse"></div>
<h2>Settings</h2>
<div id="settings"></div>
<h2>Inputs</h2>
<div id="inputs"></div>
<h2>Graph</h2>
<div id="graph"></div>
<div id="tip"></div>
)RFHTML";

const char* const kScript = R"RFJS(<script>
"use strict";
const errors = [];
function noteError(msg) {
  errors.push(String(msg));
  document.getElementById("errors").textContent = errors.join("\n");
  document.body.dataset.errors = String(errors.length);
}
window.addEventListener("error", e => noteError(e.message));
const SVGNS = "http://www.w3.org/2000/svg";
function svgEl(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(e);
  return e;
}
function htmlEl(tag, attrs, parent, text) {
  const e = document.createElement(tag);
  for (const k in (attrs || {})) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  if (parent) parent.appendChild(e);
  return e;
}
function fmtBytes(b) {
  const u = ["B", "KiB", "MiB", "GiB", "TiB"]; let i = 0; b = Number(b);
  while (Math.abs(b) >= 1024 && i < u.length - 1) { b /= 1024; i++; }
  return (i === 0 ? b.toFixed(0) : b.toFixed(1)) + " " + u[i];
}
function fmtS(s) { return Number(s).toFixed(s < 10 ? 2 : 1); }
function tipOn(e, text) { e.setAttribute("data-tip", text); }
function setUpTip() {
  const tip = document.getElementById("tip");
  document.addEventListener("mousemove", ev => {
    const t = ev.target.closest ? ev.target.closest("[data-tip]") : null;
    if (!t) { tip.style.display = "none"; return; }
    tip.textContent = t.getAttribute("data-tip");
    tip.style.display = "block";
    tip.style.left = Math.min(ev.clientX + 14, window.innerWidth - 400) + "px";
    tip.style.top = (ev.clientY + 14) + "px";
  });
}
function table(parent, head, rows, leftCols, id) {
  const t = htmlEl("table", id ? {id: id} : {}, parent);
  const tr = htmlEl("tr", {}, t);
  head.forEach((h, i) => htmlEl("th", leftCols.includes(i) ? {class: "l"} : {}, tr, h));
  for (const r of rows) {
    const row = htmlEl("tr", {}, t);
    r.forEach((c, i) => htmlEl("td", leftCols.includes(i) ? {class: "l"} : {}, row, c));
  }
  return t;
}
function axis(svg, x0, x1, y, wall) {
  svgEl("line", {x1: x0, x2: x1, y1: y, y2: y, stroke: "#999"}, svg);
  const steps = [0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 30, 60, 120, 300, 600, 1200, 1800, 3600, 7200, 14400];
  let step = steps.find(s => wall / s <= 10) || 28800;
  for (let t = 0; t <= wall + 1e-9; t += step) {
    const x = x0 + (x1 - x0) * t / wall;
    svgEl("line", {x1: x, x2: x, y1: y, y2: y + 4, stroke: "#999"}, svg);
    svgEl("text", {x: x, y: y + 15, "text-anchor": "middle"}, svg).textContent = fmtS(t) + " s";
  }
}
function lineChart(parent, id, wall, t, series, levels, yMax, areas) {
  const W = 1100, H = 240, L = 80, R = 250, T = 10, B = 30;
  const svg = svgEl("svg", {id: id, width: W, height: H}, null);
  parent.appendChild(svg);
  const X = s => L + (W - L - R) * s / wall, Y = v => T + (H - T - B) * (1 - v / yMax);
  for (let k = 0; k <= 4; k++) {
    const v = yMax * k / 4;
    svgEl("line", {x1: L, x2: W - R, y1: Y(v), y2: Y(v), stroke: "#eee"}, svg);
    svgEl("text", {x: L - 4, y: Y(v) + 4, "text-anchor": "end"}, svg).textContent = fmtBytes(v);
  }
  axis(svg, L, W - R, H - B, wall);
  let ly = T + 10;
  for (const lv of levels) {
    const g = svgEl("line", {x1: L, x2: W - R, y1: Y(lv.value), y2: Y(lv.value), stroke: lv.color,
                             "stroke-dasharray": lv.dash || "6 3", "stroke-width": 1.2, class: lv.cls || "level"}, svg);
    tipOn(g, lv.label + ": " + fmtBytes(lv.value));
    svgEl("text", {x: W - R + 6, y: ly, fill: lv.color}, svg).textContent = lv.label + " " + fmtBytes(lv.value);
    ly += 14;
  }
  for (const a of areas || []) {
    const up = t.map((ti, i) => X(ti).toFixed(1) + "," + Y(a.upper[i]).toFixed(1));
    const down = t.map((ti, i) => X(ti).toFixed(1) + "," + Y(a.lower[i]).toFixed(1)).reverse();
    const p = svgEl("polygon", {points: up.concat(down).join(" "), fill: a.color, "fill-opacity": 0.45, stroke: "none",
                                class: "class-area", "data-class": a.name}, svg);
    tipOn(p, a.name + ": max " + fmtBytes(Math.max(0, ...a.values)));
    svgEl("text", {x: W - R + 6, y: ly, fill: a.color}, svg).textContent = a.name + " (stacked)";
    ly += 14;
  }
  for (const s of series) {
    const pts = t.map((ti, i) => X(ti).toFixed(1) + "," + Y(s.values[i]).toFixed(1)).join(" ");
    const p = svgEl("polyline", {points: pts, fill: "none", stroke: s.color, "stroke-width": 1.6, class: "series",
                                 "data-series": s.name}, svg);
    tipOn(p, s.name + ": max " + fmtBytes(Math.max(0, ...s.values)));
    svgEl("text", {x: W - R + 6, y: ly, fill: s.color}, svg).textContent = s.name;
    ly += 14;
  }
  return svg;
}
function drawTimeline(M, T, wall) {
  const box = document.getElementById("timeline");
  const W = 1100, L = 150, R = 20, rowH = 9, gap = 6;
  const lanesOf = T.busy_spans.map(n => n.lanes);
  const rowsOf = lanesOf.map(lanes => lanes.filter(l => l.length > 0).length || 1);
  const H = 20 + rowsOf.reduce((a, r) => a + r * rowH + gap, 0) + 30;
  const svg = svgEl("svg", {id: "timeline-chart", width: W, height: H}, null);
  box.appendChild(svg);
  const X = s => L + (W - L - R) * s / wall;
  let y = 20;
  T.busy_spans.forEach((n, i) => {
    const g = svgEl("g", {class: "lane", "data-node": n.node}, svg);
    const m = M.nodes[i] || {};
    const label = svgEl("text", {x: 4, y: y + rowsOf[i] * rowH / 2 + 4}, g);
    label.textContent = n.node;
    tipOn(label, n.node + " (" + (m.op || "") + ")\nbusy " + fmtS(m.busy_seconds || 0) + " s, waiting for a thread " +
          fmtS(m.waiting_for_thread_seconds || 0) + " s, short of memory " + fmtS(m.short_of_memory_seconds || 0) +
          " s, blocked " + fmtS(m.blocked_seconds || 0) + " s, starved " +
          fmtS(m.starved_seconds || 0) + " s");
    svgEl("rect", {x: L, y: y - 1, width: W - L - R, height: rowsOf[i] * rowH + 2, fill: i % 2 ? "#fafafa" : "#f2f5fa"}, g);
    let row = 0;
    n.lanes.forEach((lane, k) => {
      if (lane.length === 0) return;
      for (const s of lane) {
        const w = Math.max(0.6, X(s[1]) - X(s[0]));
        const frac = s[1] > s[0] ? Math.min(1, s[2] / (s[1] - s[0])) : 1;
        const r = svgEl("rect", {x: X(s[0]).toFixed(2), y: y + row * rowH, width: w.toFixed(2), height: rowH - 2,
                                 fill: "hsl(" + (210 - 25 * (i % 7)) + ",60%,45%)", "fill-opacity": (0.35 + 0.65 * frac).toFixed(2),
                                 class: "span"}, g);
        tipOn(r, n.node + ", thread lane " + k + "\n" + fmtS(s[0]) + "–" + fmtS(s[1]) + " s, busy " + fmtS(s[2]) + " s");
      }
      row++;
    });
    y += rowsOf[i] * rowH + gap;
  });
  axis(svg, L, W - R, y + 2, wall);
  const ph = T.samples.phases || [];
  for (const p of ph) {
    const x = X(T.samples.t[p.sample]);
    const mk = svgEl("line", {x1: x, x2: x, y1: 4, y2: 14, stroke: "#c60", class: "phase"}, svg);
    tipOn(mk, fmtS(T.samples.t[p.sample]) + " s: " + p.phase);
  }
}
function drawMemory(M, T, D, wall) {
  const s = T.samples, run = M.run;
  const peak = run.peak_accounted_bytes;
  const sampledPeak = Math.max(0, ...s.accounted_bytes);
  const levels = [
    {label: "budget (accounted)", value: run.budget_bytes, color: "#b00"},
    {label: "spill threshold", value: D.buffer_spill_bytes || 0, color: "#d70"},
    {label: "backpressure threshold", value: D.source_pause_bytes || 0, color: "#990"},
    {label: "peak accounted (exact)", value: peak, color: "#06c", dash: "2 2", cls: "peak"},
  ];
  // The classes stacked, bottom up, under the total: what the budget let in by which rule.
  const byClass = s.class_bytes || {};
  const classColors = {bookkeeping: "#999", source: "#cc3", buffer: "#e93", work: "#5a5"};
  const areas = [];
  let below = s.t.map(() => 0);
  for (const name of ["bookkeeping", "source", "buffer", "work"]) {
    const values = byClass[name];
    if (!values) continue;
    const upper = below.map((b, i) => b + values[i]);
    areas.push({name: name, values: values, lower: below, upper: upper, color: classColors[name]});
    below = upper;
  }
  const box = document.getElementById("memory");
  const svg = lineChart(box, "memory-chart", wall, s.t,
    [{name: "accounted", values: s.accounted_bytes, color: "#06c"}], levels,
    1.05 * Math.max(run.budget_bytes, peak, ...below, 1), areas);
  svg.setAttribute("data-peak", String(peak));
  svg.setAttribute("data-classes", String(areas.length));
  svg.setAttribute("data-sampled-peak", String(sampledPeak));
  const rssMax = Math.max(0, ...s.rss_bytes);
  const rss = lineChart(box, "rss-chart", wall, s.t,
    [{name: "RSS", values: s.rss_bytes, color: "#e80"}],
    [{label: "--memory", value: run.memory_bytes, color: "#555"},
     {label: "peak RSS (exact)", value: run.peak_rss_bytes, color: "#e80", dash: "2 2"}],
    1.05 * Math.max(run.memory_bytes, rssMax, run.peak_rss_bytes, 1));
  rss.setAttribute("data-peak-rss", String(run.peak_rss_bytes));
}
function drawSpill(T, wall) {
  const s = T.samples;
  const most = Math.max(0, ...s.spilled_bytes, ...s.read_back_bytes);
  if (most === 0) htmlEl("div", {class: "note", id: "spill-none"}, document.getElementById("spill"), "Nothing was spilled.");
  const yMax = 1.05 * Math.max(1024, most);
  lineChart(document.getElementById("spill"), "spill-chart", wall, s.t,
    [{name: "spilled", values: s.spilled_bytes, color: "#a0a"},
     {name: "read back", values: s.read_back_bytes, color: "#0a6"}], [], yMax);
}
function drawStages(M, D) {
  // Each stage's MB/s against the device's read bandwidth, where the user gave it: never guessed.
  const bw = D.read_bandwidth_mbytes_per_second;
  htmlEl("div", {class: "note", id: "read-bandwidth", "data-mbps": bw ? String(bw) : "unknown"},
    document.getElementById("stages"),
    bw ? "Read bandwidth of the work directory's device: " + bw + " MB/s (" + (D.read_bandwidth_from || "") +
         "); \"of read bw\" is each stage's MB/s as a share of it."
       : "Read bandwidth of the work directory's device: " + (D.read_bandwidth_from || "unknown") + ".");
  const share = n => bw ? (100 * n.mbytes_per_second / bw).toFixed(1) + " %" : "unknown";
  const rows = M.nodes.map(n => [n.id, n.op, String(n.chunks_in), String(n.chunks_out),
    (Math.max(n.points_in, n.points_out) / 1e6).toFixed(2), fmtS(n.busy_seconds), fmtS(n.busy_thread_seconds),
    fmtS(n.waiting_for_thread_seconds), fmtS(n.short_of_memory_seconds || 0), fmtS(n.blocked_seconds), fmtS(n.starved_seconds), fmtS(n.active_seconds),
    n.mpoints_per_second.toFixed(2), n.mbytes_per_second.toFixed(1), share(n), fmtBytes(n.spilled_bytes),
    fmtBytes(n.read_back_bytes), fmtBytes(n.peak_accounted_bytes)]);
  table(document.getElementById("stages"), ["node", "op", "chunks in", "out", "Mpoints", "busy s", "thread s",
    "waiting for a thread s", "short of memory s", "blocked s", "starved s", "active s", "Mpt/s", "MB/s", "of read bw", "spilled", "read back",
    "peak accounted"], rows, [0, 1], "stage-table");
}
function collectGrid(T) {
  const cells = new Map();
  T.units.forEach(nu => {
    for (const u of nu.units) {
      const base = u.name.split("/").pop();
      const m = /^(.*?)_(-?\d+)_(-?\d+)_(-?\d+)$/.exec(base);
      if (!m) continue;
      let c = cells.get(base);
      if (!c) { c = {name: base, i: +m[2], j: +m[3], k: +m[4], nodes: new Map()}; cells.set(base, c); }
      let n = c.nodes.get(nu.node);
      if (!n) { n = {points: 0, faces: 0, busy: 0, jobs: 0, units: 0, shards: 0, first: u.first, last: u.last, replayed: false}; c.nodes.set(nu.node, n); }
      n.points += u.points_in; n.faces += (u.counters && u.counters.faces) || 0; n.busy += u.busy_thread_seconds;
      n.jobs += u.jobs; n.units += 1; n.shards = Math.max(n.shards, u.shards, u.name.includes("/") ? n.units : 0);
      n.first = Math.min(n.first, u.first); n.last = Math.max(n.last, u.last); n.replayed = n.replayed || u.replayed;
    }
  });
  for (const c of cells.values()) {
    c.points = 0; c.faces = 0;
    for (const n of c.nodes.values()) { c.points = Math.max(c.points, n.points); c.faces = Math.max(c.faces, n.faces); }
  }
  return [...cells.values()].filter(c => c.points > 0);
}
function colour(v, max) {
  if (!(max > 0) || !(v > 0)) return "#eee";
  const f = Math.log(1 + v) / Math.log(1 + max);
  return "hsl(" + (55 - 55 * f).toFixed(0) + ",90%," + (85 - 50 * f).toFixed(0) + "%)";
}
function drawUnitMap(T) {
  const cells = collectGrid(T);
  const box = document.getElementById("unitmap"), bar = document.getElementById("mapbar");
  if (cells.length === 0) { htmlEl("div", {class: "note", id: "unitmap-empty"}, box, "No unit of this run has a name that ends in grid coordinates."); return; }
  const is = cells.map(c => c.i), js = cells.map(c => c.j), ks = [...new Set(cells.map(c => c.k))].sort((a, b) => a - b);
  const i0 = Math.min(...is), i1 = Math.max(...is), j0 = Math.min(...js), j1 = Math.max(...js);
  const ni = i1 - i0 + 1, nj = j1 - j0 + 1;
  const size = Math.max(6, Math.min(28, Math.floor(1000 / (ni * Math.min(ks.length, 4) + 4))));
  const svg = svgEl("svg", {id: "unitmap-chart", width: Math.min(ks.length, 4) * (ni * size + 30) + 20,
                            height: Math.ceil(ks.length / 4) * (nj * size + 40) + 10}, null);
  box.appendChild(svg);
  const rects = [];
  ks.forEach((k, p) => {
    const ox = 10 + (p % 4) * (ni * size + 30), oy = 20 + Math.floor(p / 4) * (nj * size + 40);
    svgEl("text", {x: ox, y: oy - 6}, svg).textContent = "k = " + k;
    svgEl("rect", {x: ox, y: oy, width: ni * size, height: nj * size, fill: "none", stroke: "#ccc"}, svg);
    for (const c of cells.filter(c => c.k === k)) {
      const r = svgEl("rect", {x: ox + (c.i - i0) * size, y: oy + (j1 - c.j) * size, width: size - 1, height: size - 1,
                               class: "voxel-cell", "data-unit": c.name, stroke: "#fff"}, svg);
      let tip = c.name + "  (i " + c.i + ", j " + c.j + ", k " + c.k + ")\npoints " + c.points + ", triangles " + c.faces;
      for (const [node, n] of c.nodes) {
        tip += "\n" + node + ": " + n.units + (n.units > 1 ? " shards" : " unit") + (n.shards > 1 && n.units === 1 ? " of " + n.shards + " shards" : "") +
               ", " + n.jobs + " jobs, " + fmtS(n.busy) + " thread s, " + fmtS(n.first) + "–" + fmtS(n.last) + " s, " + n.points + " points in" +
               (n.faces ? ", " + n.faces + " triangles" : "") + (n.replayed ? ", replayed" : "");
      }
      tipOn(r, tip);
      rects.push([r, c]);
    }
  });
  const maxP = Math.max(...cells.map(c => c.points)), maxF = Math.max(...cells.map(c => c.faces));
  function paint(by) {
    for (const [r, c] of rects) r.setAttribute("fill", by === "points" ? colour(c.points, maxP) : colour(c.faces, maxF));
    for (const b of bar.querySelectorAll("button")) b.className = b.dataset.by === by ? "on" : "";
  }
  for (const by of ["points", "triangles"]) {
    const b = htmlEl("button", {"data-by": by}, bar, "colour by " + by);
    b.addEventListener("click", () => paint(by));
  }
  htmlEl("span", {class: "note"}, bar, cells.length + " non-empty units, log colour scale");
  paint("points");
}
function drawReuse(M, T) {
  const run = M.run, box = document.getElementById("reuse");
  const any = run.skipped_units + run.replayed_units + run.reused_streams > 0;
  htmlEl("div", {id: "reuse-summary"}, box, any
    ? "Reused from the journal: " + run.skipped_units + " finished units skipped, " + run.replayed_units +
      " replayed from checkpoints, " + run.reused_streams + " input streams not read at all."
    : "Nothing was reused: every unit ran.");
  if (run.journal_note) htmlEl("div", {class: "note"}, box, run.journal_note);
  const rows = [];
  T.units.forEach((nu, i) => {
    const replayed = nu.units.filter(u => u.replayed).length;
    const m = M.nodes[i] || {};
    rows.push([nu.node, String(nu.units.length), String(replayed), String(m.chunks_in || 0),
               (m.chunks_in || 0) + (m.chunks_out || 0) === 0 ? "nothing ran (reused or not needed)" : ""]);
  });
  table(box, ["node", "units run", "of them replayed", "chunks in", ""], rows, [0, 4]);
}
function drawDescription(M, D) {
  const run = M.run;
  table(document.getElementById("settings"), ["setting", "value"], [
    ["graph", D.graph_file || ""], ["rangeflow version", D.version || ""], ["work directory", D.work_dir || ""],
    ["threads", String(run.threads)], ["--memory", fmtBytes(run.memory_bytes)], ["accounted budget", fmtBytes(run.budget_bytes)],
    ["backpressure above", fmtBytes(D.source_pause_bytes || 0)], ["spill above", fmtBytes(D.buffer_spill_bytes || 0)],
    ["tile rows", String(D.tile_rows || "from tile bytes")], ["tile bytes", fmtBytes(D.tile_bytes || 0)],
    ["wall", fmtS(run.wall_seconds) + " s"], ["peak RSS", fmtBytes(run.peak_rss_bytes)],
    ["peak accounted", fmtBytes(run.peak_accounted_bytes)], ["streams", String(run.streams)]], [0, 1]);
  table(document.getElementById("inputs"), ["node", "stream", "identity"],
        (D.inputs || []).map(i => [i.node, i.name, i.identity]), [0, 1, 2]);
  const g = table(document.getElementById("graph"), ["id", "op", "inputs", "checkpoint", "params"],
        (D.graph || []).map(n => [n.id, n.op, n.inputs.join(", "), n.checkpoint ? "yes" : "",
          Object.entries(n.params).map(([k, v]) => k + ": " + v).join("\n")]), [0, 1, 2, 3, 4]);
  for (const td of g.querySelectorAll("tr td:last-child")) { td.className = "params"; td.style.whiteSpace = "pre"; }
}
function main() {
  const M = JSON.parse(document.getElementById("rf-metrics").textContent);
  const T = JSON.parse(document.getElementById("rf-timeline").textContent);
  const D = M.described || {};
  const run = M.run;
  let wall = Math.max(run.wall_seconds, 1e-3, ...T.samples.t);
  document.getElementById("title").textContent = "rangeflow run report: " + (D.graph_file || "graph");
  const st = document.getElementById("status");
  st.textContent = (run.failed ? "FAILED: " + run.error : run.interrupted ? "Interrupted (clean stop); run again to go on." : "Finished.") +
    "  " + fmtS(run.wall_seconds) + " s wall, " + run.threads + " threads, peak RSS " + fmtBytes(run.peak_rss_bytes) +
    ", peak accounted " + fmtBytes(run.peak_accounted_bytes) + " of " + fmtBytes(run.budget_bytes) + " (--memory " + fmtBytes(run.memory_bytes) + ")";
  if (run.failed) st.className = "bad";
  setUpTip();
  drawTimeline(M, T, wall);
  drawMemory(M, T, D, wall);
  drawSpill(T, wall);
  drawStages(M, D);
  drawUnitMap(T);
  drawReuse(M, T);
  drawDescription(M, D);
}
try { main(); } catch (e) { noteError(e && e.stack ? e.stack : e); }
document.body.dataset.rendered = "1";
if (!document.body.dataset.errors) document.body.dataset.errors = "0";
</script>
</body></html>
)RFJS";

/// JSON text safe inside a <script> element: "</" would end it.
std::string embeddable(const nlohmann::json& j) {
    std::string text = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    std::string out;
    out.reserve(text.size() + 16);
    for (std::size_t i = 0; i < text.size(); ++i) {
        if (text[i] == '<' && i + 1 < text.size() && text[i + 1] == '/') {
            out += "<\\/";
            ++i;
        } else {
            out += text[i];
        }
    }
    return out;
}

std::string readWhole(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw RuntimeError(path.string() + ": cannot read it: the report is made from a work "
                           "directory's metrics.json and timeline.json, which every run writes; "
                           "check the path, or run the graph again with this --work");
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

nlohmann::json parsed(const std::string& text, const std::string& what) {
    try {
        return nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
        throw RuntimeError(what + ": not valid JSON (" + e.what() + "); run the graph again to "
                           "write it anew");
    }
}

} // namespace

std::string runReportHtml(const std::string& metricsJson, const std::string& timelineJson,
                          std::optional<double> readBandwidthMBps) {
    nlohmann::json metrics = parsed(metricsJson, "metrics.json");
    if (readBandwidthMBps) {
        nlohmann::json& described = metrics["described"];
        described["read_bandwidth_mbytes_per_second"] = *readBandwidthMBps;
        described["read_bandwidth_from"] = "rangeflow report --read-bandwidth";
    }
    const nlohmann::json timeline = parsed(timelineJson, "timeline.json");
    std::string html = kHead;
    html += "<script id=\"rf-metrics\" type=\"application/json\">" + embeddable(metrics) + "</script>\n";
    html += "<script id=\"rf-timeline\" type=\"application/json\">" + embeddable(timeline) + "</script>\n";
    html += kScript;
    return html;
}

void writeRunReport(const std::filesystem::path& workDir, const std::filesystem::path& path,
                    std::optional<double> readBandwidthMBps) {
    const std::string metrics = readWhole(workDir / "metrics.json");
    const std::string timeline = readWhole(workDir / "timeline.json");
    std::string html;
    try {
        html = runReportHtml(metrics, timeline, readBandwidthMBps);
    } catch (const RuntimeError& e) {
        throw RuntimeError(workDir.string() + "/" + e.what());
    }
    if (!path.parent_path().empty()) std::filesystem::create_directories(path.parent_path());
    writeFileAtomically(path, html);
}

} // namespace rf
