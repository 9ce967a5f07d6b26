// The --live page's script: draws the run's state (embedded in the page, then kept current by the /events
// stream) with uPlot. Read-only: it only GETs from the server that served it. Drawing is batched to one
// animation frame; the stream's own state message (on connect, or when this page fell behind) replaces all.
(function () {
  "use strict";
  var state = JSON.parse(document.getElementById("state").textContent);
  var traceChart = null, traceKind = null, resultChart = null;
  var tableKey = "", peaksKey = "", framesKey = "";
  var MAX_TABLE_ROWS = 500;
  var $ = function (id) { return document.getElementById(id); };

  function fmt(v, digits) {
    if (v === null || v === undefined) return "–";
    if (typeof v === "number") return Number.isInteger(v) ? String(v) : v.toFixed(digits === undefined ? 2 : digits);
    return String(v);
  }
  function el(tag, text, cls) {
    var e = document.createElement(tag);
    if (text !== undefined) e.textContent = text;
    if (cls) e.className = cls;
    return e;
  }
  function peak(y) {
    var m = null;
    y.forEach(function (v) { if (v !== null && (m === null || v > m)) m = v; });
    return m;
  }
  function width(node) { return Math.max(320, (node.clientWidth || 800) - 8); }
  function procedure() { return (state.run || {}).procedure || "pull"; }

  // the run: banner, title, progress ----------------------------------------------------------------------
  function renderRun() {
    var run = state.run || {}, src = run.source || "";
    document.body.dataset.source = src;
    document.body.dataset.status = state.end ? state.end.status : (state.run ? "running" : "waiting");
    var banner = $("banner");
    banner.className = "banner " + src;
    banner.hidden = !(src === "simulated" || src === "peer");
    banner.textContent = src === "simulated" ? "SIMULATED — no device was measured: the data come from the simulator"
      : src === "peer" ? "PEER — the devices are protocol peers, not a bench: the data are not a measurement" : "";
    $("title").textContent = run.title || run.name || "Waiting for the run to start";
    $("runline").textContent = state.run ? [run.name, run.procedure, run.n_trials + " trials", run.folder].join(" · ") : "";
    var done = {};
    state.rows.forEach(function (r) { done[r.trial] = r.status; });
    var n = Object.keys(done).length, failed = Object.keys(done).filter(function (k) { return done[k] === "failed"; });
    var text = state.run ? n + " of " + run.n_trials + " trials done" + (failed.length ? ", " + failed.length + " failed" : "") : "";
    if (src) text = "source: " + src + (text ? " · " + text : "");
    if (state.end) text = "run " + state.end.status + ": " + state.end.n_ok + " ok, " + state.end.n_failed + " failed of " + state.end.n_total;
    $("progress").textContent = text;
    // detect-like trials have frames and no trace: the picture takes the wide column
    var traced = (state.current && state.current.kind) || state.last;
    document.querySelector("main").classList.toggle("frames-first", !!((state.frames || []).length && !traced));
  }

  // the running trial: its trace (force or W_n) -------------------------------------------------------------
  function traceOptions(kind, w) {
    var isW = kind === "w";
    return {
      width: w, height: 280, legend: { show: false }, cursor: { show: false },
      scales: { x: { time: false }, y: isW ? { range: [0, 1.05] } : { range: function (u, lo, hi) { return [Math.min(0, lo), Math.max(1, hi * 1.08)]; } } },
      axes: [{ label: "t (s)" }, { label: isW ? "W_n" : "force (N)" }],
      series: [{}, { label: isW ? "W" : "F", stroke: isW ? "#7b3fb5" : "#1f5fa8", width: 2 }],
    };
  }
  function renderTrial() {
    var cur = state.current, box = $("trial");
    box.dataset.trial = cur ? cur.trial : "";
    box.dataset.samples = cur ? cur.n_samples : 0;
    box.dataset.kind = cur && cur.kind ? cur.kind : "";
    if (!cur) {
      $("trial-title").textContent = state.end ? "The run has ended" : "No trial running";
      $("trial-now").textContent = "";
    } else {
      var f = Object.keys(cur.factors || {}).map(function (k) { return k + "=" + cur.factors[k]; }).join("  ");
      var of = state.run ? "/" + state.run.n_trials : "";
      var ended = state.rows.some(function (r) { return r.trial === cur.trial; });
      $("trial-title").textContent = "trial " + cur.trial + of + (cur.rep ? " rep " + cur.rep : "") + "   " + f + (ended ? "   (finished)" : "");
      var y = cur.y, last = y.length ? y[y.length - 1] : null, now = "";
      if (cur.kind === "force") {
        now = "F = " + fmt(last) + " N   peak so far " + fmt(peak(y)) + " N";
      } else if (cur.kind === "w") {
        now = "W_n = " + fmt(last) + "   decision: " + (cur.decision || "not yet");
      } else {
        now = cur.text || "";
      }
      $("trial-now").textContent = now + (cur.n_samples ? "   (" + cur.n_samples + " samples)" : "");
    }
    // until the running trial's first sample, the last trial that had samples stays on the chart
    var shown = cur && cur.kind ? cur : state.last, chartBox = $("trace-chart");
    $("trace-caption").textContent = shown && shown !== cur ? "the chart shows trial " + shown.trial +
      ", the last one with samples" + (shown.kind === "force" ? " (peak " + fmt(peak(shown.y)) + " N)" : " (decision: " + (shown.decision || "none") + ")") : "";
    chartBox.hidden = !shown;
    if (!shown) return;
    if (!traceChart || traceKind !== shown.kind) {
      if (traceChart) traceChart.destroy();
      chartBox.textContent = "";
      traceChart = new uPlot(traceOptions(shown.kind, width(chartBox)), [shown.t_s, shown.y], chartBox);
      traceKind = shown.kind;
    } else {
      traceChart.setData([shown.t_s, shown.y]);
    }
  }

  // the result of each trial so far: chart and list ---------------------------------------------------------
  function renderResults() {
    var res = state.result || { name: "result", unit: "", values: [] };
    var unit = res.unit ? " (" + res.unit + ")" : "";
    var title = res.column === "peak_force_N" ? "Peak of each trial, F_p" + unit : "Result of each trial, " + res.name + unit;
    $("results-title").textContent = title;
    var vals = res.values.slice().sort(function (a, b) { return a.trial - b.trial; });
    var key = JSON.stringify(vals);
    if (key === peaksKey) return;
    peaksKey = key;
    var list = $("peaks");
    list.textContent = "";
    vals.forEach(function (v) {
      var li = el("li", "#" + v.trial + (v.part ? " " + v.part : "") + "  " + (v.value === null ? v.status : fmt(v.value) + (res.unit ? " " + res.unit : "")),
        v.status === "ok" ? "" : "failed");
      li.dataset.trial = v.trial;
      li.dataset.value = v.value === null ? "" : v.value;
      list.appendChild(li);
    });
    var box = $("results-chart");
    var data = [vals.map(function (v) { return v.trial; }), vals.map(function (v) { return v.value; })];
    if (!vals.length) { box.hidden = true; return; }
    box.hidden = false;
    if (!resultChart) {
      box.textContent = "";
      resultChart = new uPlot({
        width: width(box), height: 200, legend: { show: false }, cursor: { show: false },
        scales: { x: { time: false, range: function () { return [0.5, ((state.run || {}).n_trials || vals.length) + 0.5]; } },
          y: { range: function (u, lo, hi) { return [Math.min(0, lo), Math.max(1, hi * 1.1)]; } } },
        axes: [{ label: "trial", incrs: [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000] },
          { label: res.name + unit }],
        series: [{}, { stroke: "#c0392b", width: 0, paths: function () { return null; },
          points: { show: true, size: 8, fill: "#c0392b", stroke: "#c0392b" } }],
      }, data, box);
    } else {
      resultChart.setData(data);
    }
  }

  // the run's table: trials.csv as it grows ----------------------------------------------------------------
  function renderTable() {
    var rows = state.rows;
    var key = rows.length + ":" + (rows.length ? JSON.stringify(rows[rows.length - 1]) : "");
    if (key === tableKey) return;
    tableKey = key;
    var cols = [];
    rows.forEach(function (r) { Object.keys(r).forEach(function (c) { if (cols.indexOf(c) < 0) cols.push(c); }); });
    var head = $("rows").tHead, body = $("rows").tBodies[0];
    head.textContent = "";
    body.textContent = "";
    var tr = el("tr");
    cols.forEach(function (c) { tr.appendChild(el("th", c)); });
    head.appendChild(tr);
    rows.slice(-MAX_TABLE_ROWS).forEach(function (r) {
      var row = el("tr", undefined, r.status === "ok" ? "" : "failed");
      row.dataset.trial = r.trial;
      cols.forEach(function (c) { row.appendChild(el("td", fmt(r[c], 3))); });
      body.appendChild(row);
    });
    $("table-count").textContent = rows.length > MAX_TABLE_ROWS
      ? "(the last " + MAX_TABLE_ROWS + " of " + rows.length + " rows; trials.csv has all)" : "(" + rows.length + " rows)";
  }

  // the latest depth frame with its handholds (detect, slope, evaluate, map trials) ---------------------------
  function renderFrames() {
    var frames = state.frames || [];
    $("frames").hidden = !frames.length;
    if (!frames.length) return;
    var last = frames[frames.length - 1], key = String(last.index);
    if (key === framesKey) return;
    framesKey = key;
    $("frame-img").src = "/frame/" + last.index + ".png";
    $("frame-caption").textContent = "trial " + last.trial + ", frame " + (last.index + 1) + " of the run";
  }

  function renderNotes() {
    var notes = state.notes || [];
    $("notes").hidden = !notes.length;
    var ul = $("note-list");
    ul.textContent = "";
    notes.forEach(function (n) { ul.appendChild(el("li", n)); });
  }

  function render() {
    renderRun();
    renderTrial();
    renderResults();
    renderTable();
    renderFrames();
    renderNotes();
  }

  // events from the stream, folded as the server folds them (suregrip/report/live/state.py) -------------------
  function apply(ev) {
    var cur = state.current;
    switch (ev.event) {
      case "trial_start":
        if (cur && cur.kind) state.last = cur;
        state.current = { trial: ev.trial, rep: ev.rep, factors: ev.factors || {}, kind: null, t_s: [], y: [],
          n_samples: 0, decision: null, text: "" };
        break;
      case "force":
      case "w":
        if (!cur || cur.trial !== ev.trial) {
          cur = state.current = { trial: ev.trial, rep: null, factors: {}, kind: null, t_s: [], y: [], n_samples: 0,
            decision: null, text: "" };
        }
        cur.kind = ev.event;
        cur.t_s.push(ev.t_s);
        cur.y.push(ev.event === "force" ? ev.force_N : ev.W);
        cur.n_samples += 1;
        if (ev.decision) cur.decision = ev.decision;
        break;
      case "live":
        if (cur) cur.text = ev.text;
        break;
      case "frame":
        state.frames.push({ index: ev.index, trial: ev.trial });
        break;
      case "trial_end":
        state.rows = state.rows.filter(function (r) { return r.trial !== ev.trial; }).concat(ev.rows);
        state.result.values = state.result.values.filter(function (v) { return v.trial !== ev.trial; }).concat(ev.results);
        break;
      case "note":
        state.notes.push(ev.text);
        break;
      case "run_end":
        state.end = ev;
        break;
    }
  }

  var pending = false;
  function schedule() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(function () { pending = false; render(); });
  }

  render();
  if (state.end) { $("conn").textContent = "the run has ended"; return; }
  var source = new EventSource("/events");
  source.addEventListener("state", function (e) { state = JSON.parse(e.data); $("conn").textContent = "live"; schedule(); });
  source.addEventListener("events", function (e) {
    var batch = JSON.parse(e.data);
    batch.events.forEach(apply);
    state.seq = batch.seq;
    if (state.end) { source.close(); $("conn").textContent = "the run has ended"; }
    schedule();
  });
  source.onerror = function () { if (!state.end) $("conn").textContent = "reconnecting…"; };
})();
