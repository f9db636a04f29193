// uavmesh live dashboard: follows /ws and draws on two canvases (no libraries, no CDN).
"use strict";
(function () {
  const COLOURS = ["#ff6b6b", "#4dabf7", "#ffd43b", "#69db7c", "#da77f2", "#ff922b", "#3bc9db", "#f783ac"];
  const PLOT_POINTS = 3000;
  const live = {
    fleet: [], grid: null, tracks: {}, gas: [], plume: null, plans: {}, progress: {},
    belief: null, beliefImage: null, series: { key: null, t: [], v: [] },
  };
  // What the browser test and bench/dashboard.py read back.
  const probe = window.uavmesh = { rendered: [], aircraftDrawn: 0, updates: 0 };
  const colourOf = {};

  function colour(uav) {
    if (!(uav in colourOf)) colourOf[uav] = COLOURS[Object.keys(colourOf).length % COLOURS.length];
    return colourOf[uav];
  }
  const fmt = (v, digits) => (v === null || v === undefined ? "-" : Number(v).toFixed(digits));
  const ms = (v) => (v === null || v === undefined ? "-" : (v * 1e3).toFixed(0));

  // -- the map --------------------------------------------------------------------------------
  function extent() {
    if (live.grid) return [0, 0, live.grid.width, live.grid.height];
    let xs = [], ys = [];
    for (const t of Object.values(live.tracks)) for (const [x, y] of t) { xs.push(x); ys.push(y); }
    if (!xs.length) return [-10, -10, 10, 10];
    const x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
    const pad = Math.max(5, 0.1 * Math.max(x1 - x0, y1 - y0));
    return [x0 - pad, y0 - pad, x1 + pad, y1 + pad];
  }

  function drawMap() {
    const canvas = document.getElementById("map");
    if (live.grid) {  // the canvas takes the map's shape
      const height = Math.round(canvas.width * live.grid.height / live.grid.width);
      if (canvas.height !== height) canvas.height = height;
    }
    const g = canvas.getContext("2d");
    const [x0, y0, x1, y1] = extent();
    const s = Math.min(canvas.width / (x1 - x0), canvas.height / (y1 - y0));
    const px = (x) => (x - x0) * s, py = (y) => canvas.height - (y - y0) * s;
    g.fillStyle = "#000"; g.fillRect(0, 0, canvas.width, canvas.height);
    if (live.beliefImage && live.grid) {
      g.imageSmoothingEnabled = false;
      g.drawImage(live.beliefImage, px(0), py(live.grid.height), live.grid.width * s, live.grid.height * s);
    }
    if (live.grid) {
      g.strokeStyle = "#f03e3e"; g.lineWidth = 2; g.beginPath();
      live.grid.geofence.forEach(([x, y], i) => (i ? g.lineTo(px(x), py(y)) : g.moveTo(px(x), py(y))));
      g.closePath(); g.stroke();
    }
    let top = 1e-9;
    for (const [, , ppm] of live.gas) top = Math.max(top, ppm);
    for (const [x, y, ppm] of live.gas) {
      const a = Math.min(1, Math.max(0, ppm) / top), r = 1.5 + 3 * a;
      g.fillStyle = `rgba(230, 0, 200, ${0.35 + 0.65 * a})`;
      g.fillRect(px(x) - r, py(y) - r, 2 * r, 2 * r);
    }
    if (live.plume && live.plume.source) {
      const [sx, sy] = live.plume.source;
      g.strokeStyle = "#fff"; g.lineWidth = 2; g.beginPath();
      g.arc(px(sx), py(sy), 8, 0, 2 * Math.PI); g.stroke();
    }
    for (const [uav, track] of Object.entries(live.tracks)) {
      g.strokeStyle = colour(uav); g.lineWidth = 1.5; g.beginPath();
      track.forEach(([x, y], i) => (i ? g.lineTo(px(x), py(y)) : g.moveTo(px(x), py(y))));
      g.stroke();
    }
    g.setLineDash([5, 4]);
    for (const [uav, plan] of Object.entries(live.plans)) {
      if (!plan.path || plan.path.length < 2) continue;
      g.strokeStyle = colour(uav); g.lineWidth = 2; g.beginPath();
      plan.path.forEach(([x, y], i) => (i ? g.lineTo(px(x), py(y)) : g.moveTo(px(x), py(y))));
      g.stroke();
    }
    g.setLineDash([]);
    let drawn = 0;
    for (const line of live.fleet) {
      if (line.x === null || line.x === undefined) continue;
      const h = line.heading === null || line.heading === undefined ? Math.PI / 2 : line.heading;
      g.save(); g.translate(px(line.x), py(line.y)); g.rotate(-h);
      g.fillStyle = colour(line.uav); g.strokeStyle = "#000"; g.lineWidth = 1;
      g.beginPath(); g.moveTo(11, 0); g.lineTo(-7, 6); g.lineTo(-4, 0); g.lineTo(-7, -6); g.closePath();
      g.fill(); g.stroke(); g.restore();
      g.fillStyle = "#fff"; g.font = "11px sans-serif"; g.fillText(line.uav, px(line.x) + 9, py(line.y) - 9);
      drawn += 1;
    }
    probe.aircraftDrawn = drawn;
  }

  // -- tables ---------------------------------------------------------------------------------
  function cell(tr, text, cls) {
    const td = document.createElement("td"); td.textContent = text;
    if (cls) td.className = cls; tr.appendChild(td);
  }

  function drawFleet() {
    const body = document.querySelector("#fleet tbody");
    body.replaceChildren();
    for (const f of live.fleet) {
      const tr = document.createElement("tr"); tr.dataset.uav = f.uav; tr.dataset.packets = f.packets;
      cell(tr, f.uav); cell(tr, f.last_seen_s === null ? "-" : fmt(f.last_seen_s, 1) + " s");
      cell(tr, f.packets); cell(tr, f.drops); cell(tr, ms(f.delay_p50)); cell(tr, ms(f.delay_p95));
      cell(tr, f.plan_round === null ? "-" : f.plan_round);
      cell(tr, f.status, f.status === "ok" ? "status-ok" : "status-bad");
      body.appendChild(tr);
    }
  }

  function drawLinks(lines) {
    const body = document.querySelector("#links tbody");
    body.replaceChildren();
    for (const s of lines) {
      const tr = document.createElement("tr");
      cell(tr, s.uav); cell(tr, s.topic); cell(tr, s.packets); cell(tr, s.drops);
      cell(tr, fmt(s.drop_rate, 2)); cell(tr, s.duplicates); cell(tr, ms(s.delay_median)); cell(tr, ms(s.delay_p95));
      body.appendChild(tr);
    }
  }

  function drawProgress() {
    const p = live.progress, parts = [];
    probe.progress = p;
    if (p.t !== undefined && p.t !== null) parts.push(`t ${fmt(p.t, 0)} s`);
    if (p.rounds !== undefined && p.rounds !== null) parts.push(`rounds ${p.rounds}`);
    if (p.information_gain !== undefined && p.information_gain !== null) parts.push(`information gain ${fmt(100 * p.information_gain, 1)} %`);
    if (p.wind_rmse !== undefined && p.wind_rmse !== null) parts.push(`wind RMSE ${fmt(p.wind_rmse, 3)} cells/s`);
    document.getElementById("progress").textContent = parts.join("   ");
  }

  // -- the time-series plot -------------------------------------------------------------------
  function drawPlot() {
    const canvas = document.getElementById("plot"), g = canvas.getContext("2d");
    const { t, v } = live.series;
    g.fillStyle = "#0b0d10"; g.fillRect(0, 0, canvas.width, canvas.height);
    if (t.length < 2) return;
    const t0 = t[0], t1 = t[t.length - 1];
    let lo = Math.min(...v), hi = Math.max(...v);
    if (hi - lo < 1e-12) { lo -= 1; hi += 1; }
    const W = canvas.width - 60, H = canvas.height - 24;
    const px = (x) => 55 + ((x - t0) / (t1 - t0 || 1)) * W, py = (y) => 8 + H - ((y - lo) / (hi - lo)) * H;
    g.fillStyle = "#889"; g.font = "10px sans-serif";
    g.fillText(hi.toPrecision(5), 2, 12); g.fillText(lo.toPrecision(5), 2, H + 8);
    g.fillText(`${fmt(t1 - t0, 0)} s`, canvas.width - 40, canvas.height - 4);
    g.strokeStyle = "#4dabf7"; g.lineWidth = 1.2; g.beginPath();
    t.forEach((x, i) => (i ? g.lineTo(px(x), py(v[i])) : g.moveTo(px(x), py(v[i]))));
    g.stroke();
  }

  function seriesKey() {
    const s = document.getElementById("series-stream").value, f = document.getElementById("series-field").value;
    return s && f ? `${s}|${f}` : null;
  }

  async function loadSeries() {
    const key = seriesKey();
    live.series = { key, t: [], v: [] };
    if (!key) return drawPlot();
    const [uav, topic, field] = key.split("|");
    const q = new URLSearchParams({ uav, topic, field });
    const data = await (await fetch(`api/series?${q}`)).json();
    if (live.series.key === key) { live.series.t = data.t; live.series.v = data.values; }
    drawPlot();
  }

  let streams = [], streamsLoading = false, userPicked = false;
  const gasFirst = () => streams.some((s) => s.fields.includes("ppm"));
  async function loadStreams() {
    streamsLoading = true;
    try { streams = await (await fetch("api/streams")).json(); } finally { streamsLoading = false; }
    const pick = document.getElementById("series-stream"), keep = pick.value;
    pick.replaceChildren(...streams.map((s) => new Option(`${s.uav} ${s.topic}`, `${s.uav}|${s.topic}`)));
    if (keep && (userPicked || !gasFirst()) && streams.some((s) => `${s.uav}|${s.topic}` === keep)) {
      pick.value = keep;
    } else {  // until the operator picks: a gas stream, the mission's point
      const gas = streams.find((s) => s.fields.includes("ppm"));
      if (gas) pick.value = `${gas.uav}|${gas.topic}`;
    }
    if (pick.value !== keep) fillFields();
  }

  function fillFields() {
    const key = document.getElementById("series-stream").value;
    const s = streams.find((x) => `${x.uav}|${x.topic}` === key);
    const pick = document.getElementById("series-field");
    pick.replaceChildren(...(s ? s.fields : []).map((f) => new Option(f, f)));
    if (s && s.fields.includes("ppm")) pick.value = "ppm";
    loadSeries();
  }

  function appendSamples(samples) {
    const key = live.series.key;
    for (const s of samples) {
      if ("ppm" in s.fields) {
        const line = live.fleet.find((f) => f.uav === s.uav);
        if (line && line.x !== null) live.gas.push([line.x, line.y, s.fields.ppm]);
      }
      if (key) {
        const [uav, topic, field] = key.split("|");
        if (s.uav === uav && s.topic === topic && field in s.fields) {
          live.series.t.push(s.t); live.series.v.push(s.fields[field]);
        }
      }
      probe.rendered.push({ uav: s.uav, topic: s.topic, seq: s.seq, t: s.t, at: Date.now() });
    }
    if (probe.rendered.length > 5000) probe.rendered.splice(0, probe.rendered.length - 5000);
    if (live.series.t.length > PLOT_POINTS) {
      live.series.t.splice(0, live.series.t.length - PLOT_POINTS);
      live.series.v.splice(0, live.series.v.length - PLOT_POINTS);
    }
  }

  // -- following the station ------------------------------------------------------------------
  function takeMap(m) {
    live.grid = m.grid; live.tracks = m.tracks; live.gas = m.gas; live.plume = m.plume;
  }

  function takeBelief(b) {
    if (!b) return;
    const img = new Image();
    img.onload = () => { live.beliefImage = img; drawMap(); };
    img.src = "data:image/png;base64," + b.png;
  }

  function extendTracks() {
    for (const f of live.fleet) {
      if (f.x === null || f.x === undefined) continue;
      const t = live.tracks[f.uav] || (live.tracks[f.uav] = []);
      const last = t[t.length - 1];
      if (!last || last[0] !== f.x || last[1] !== f.y) t.push([f.x, f.y]);
    }
  }

  function onMessage(msg) {
    if (msg.map) takeMap(msg.map);
    if (msg.belief) takeBelief(msg.belief);
    if (msg.plans) live.plans = msg.plans;
    if (msg.progress) { live.progress = msg.progress; drawProgress(); }
    live.fleet = msg.fleet || live.fleet;
    if (msg.type === "update") extendTracks();
    if (msg.samples && msg.samples.length) {
      appendSamples(msg.samples);
      const known = (x) => streams.some((s) => x.uav === s.uav && x.topic === s.topic);
      if (!streamsLoading && msg.samples.some((x) => !known(x))) loadStreams();
    }
    drawFleet(); drawMap(); drawPlot();
    probe.updates += 1;
  }

  function connect() {
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    const ws = new WebSocket(`${scheme}//${location.host}${location.pathname.replace(/[^/]*$/, "")}ws`);
    const conn = document.getElementById("conn");
    ws.onopen = () => { conn.textContent = "live"; conn.className = "conn on"; };
    ws.onmessage = (e) => onMessage(JSON.parse(e.data));
    ws.onclose = () => {
      conn.textContent = "disconnected"; conn.className = "conn off";
      setTimeout(connect, 2000);
    };
  }

  async function refreshLinks() {
    try { drawLinks(await (await fetch("api/link-stats")).json()); } catch (e) { /* next time */ }
  }

  document.getElementById("series-stream").addEventListener("change", () => { userPicked = true; fillFields(); });
  document.getElementById("series-field").addEventListener("change", () => { userPicked = true; loadSeries(); });
  drawMap();
  connect();
  loadStreams();
  refreshLinks();
  setInterval(refreshLinks, 10000);  // it reads every stored row: not too often
})();
