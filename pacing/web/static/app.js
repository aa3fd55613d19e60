// The pacing page: fill the rider from a preset, check the form, post it, draw the answer.
"use strict";

const $ = (id) => document.getElementById(id);
const presets = JSON.parse($("presets").textContent);
const modelPresets = JSON.parse($("model-presets").textContent);
// The form's fields are the server's (derived from the Rider and Model dataclasses).
const FORM_FIELDS = JSON.parse($("form-fields").textContent);
const RIDER_FIELDS = FORM_FIELDS.rider;
const MODEL_FIELDS = FORM_FIELDS.model;
const EXPORT_FIELDS = FORM_FIELDS.export;
const PLAN_TITLES = { km: "Power plan, kilometre by kilometre",
                      climb: "Power plan, climb by climb (and descents, flats)" };
// The head-unit and trainer files and the links that offer them.
const EXPORT_LINKS = { "workout.fit": "download-workout-fit", "course.fit": "download-course-fit",
                       "workout.zwo": "download-workout-zwo", "workout.erg": "download-workout-erg",
                       "workout.mrc": "download-workout-mrc" };
const METHOD_NAMES = { constant: "constant critical power", heuristic: "heuristic", nlp: "NLP (optimal)",
                       exact: "exact (optimal, certified)" };

// The exact solver covers the report's model only: under any other model the NLP is chosen instead.
function reportModel() {
  return $("model_preset").value === "report" && $("inertia").value === "false" && $("fatigue").value === "cp3"
    && Number($("wind_speed_ms").value) === 0;
}

function syncMethod() {
  const exact = document.querySelector('input[name="method"][value="exact"]');
  if (!exact) return;
  const covered = reportModel();
  exact.disabled = !covered;
  if (!covered && exact.checked) document.querySelector('input[name="method"][value="nlp"]').checked = true;
}

function fillPreset() {
  const rider = presets[$("preset").value];
  for (const name of RIDER_FIELDS) $(name).value = rider[name];
  checkRider();
}

// A model preset sets every model field; the rider may then change some.
function fillModel() {
  const model = modelPresets[$("model_preset").value];
  for (const name of MODEL_FIELDS) $(name).value = String(model[name]);
}

// Cross-field rule the HTML constraints cannot say: critical power below maximum power.
function checkRider() {
  const cp = parseFloat($("cp_w").value), pm = parseFloat($("pmax_w").value);
  const msg = cp >= pm ? `Critical power (${cp} W) must be below maximum power (${pm} W).` : "";
  $("cp_w").setCustomValidity(msg);
}

function source() {
  return document.querySelector('input[name="source"]:checked')?.value || "";
}

function checkCourse() {
  const file = $("course-file"), limit = Number(file.dataset.limit);
  file.required = source() === "upload";
  const f = file.files[0];
  file.setCustomValidity(f && f.size > limit
    ? `${f.name} is ${(f.size / 2 ** 20).toFixed(1)} MB, more than the limit of ${(limit / 2 ** 20).toFixed(0)} MB.` : "");
  $("track").required = source() === "bundled";
  if (source() === "" ) $("source-upload").setCustomValidity("Choose a course: upload a file or pick a bundled one.");
  else $("source-upload").setCustomValidity("");
}

// A failed solve hides the previous results, so that they are never read as this one's.
function showError(message) {
  $("results").hidden = true;
  const box = $("error");
  box.textContent = message;
  box.hidden = false;
}

function hms(s) {
  s = Math.round(s);
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  return `${h}:${String(m).padStart(2, "0")}:${String(r).padStart(2, "0")}`;
}

function ms(s) {
  s = Math.round(s);
  return `${Math.floor(s / 60)}:${String(s % 60).padStart(2, "0")}`;
}

// The plan's columns shown in the table (plan.csv has them all).
const TABLE_COLUMNS = ["start_km", "end_km", "grade_pct", "target_power_w", "min_power_w", "max_power_w",
                       "expected_speed_kmh", "split_time_s", "elapsed_s", "exertion_end"];
const FORMATS = {
  start_km: (v) => v.toFixed(1), end_km: (v) => v.toFixed(1), distance_m: (v) => v.toFixed(0),
  grade_pct: (v) => v.toFixed(1), target_power_w: (v) => v.toFixed(0), expected_speed_kmh: (v) => v.toFixed(1),
  split_time_s: ms, elapsed_s: hms, min_power_w: (v) => v.toFixed(0), max_power_w: (v) => v.toFixed(0),
  exertion_end: (v) => v.toFixed(3),
};
const HEADERS = {
  start_km: "from [km]", end_km: "to [km]", distance_m: "length [m]", grade_pct: "grade [%]",
  target_power_w: "target power [W]", expected_speed_kmh: "speed [km/h]", split_time_s: "split [m:ss]",
  elapsed_s: "elapsed [h:mm:ss]", min_power_w: "min [W]", max_power_w: "max [W]", exertion_end: "exertion at end",
};

function renderTable(available, rows) {
  const columns = TABLE_COLUMNS.filter((c) => available.includes(c));
  const head = $("plan").tHead, body = $("plan").tBodies[0];
  head.innerHTML = "";
  body.innerHTML = "";
  const tr = head.insertRow();
  for (const c of columns) {
    const th = document.createElement("th");
    th.textContent = HEADERS[c] || c;
    tr.appendChild(th);
  }
  for (const row of rows) {
    const r = body.insertRow();
    for (const c of columns) {
      const v = row[c];
      const f = FORMATS[c] || ((x) => (typeof x === "number" ? x.toPrecision(6) : String(x)));
      r.insertCell().textContent = v === null || v === undefined ? "" : f(v);
    }
  }
}

function renderPlot(data) {
  const p = data.profile, d = p.distance_km, z = p.elevation_m, n = p.power_w.length;
  const mid = [], width = [], zmid = [], hover = [];
  const zmin = Math.min(...z), zmax = Math.max(...z), zbase = zmin - 0.08 * Math.max(zmax - zmin, 10);
  for (let i = 0; i < n; i++) {
    mid.push((d[i] + d[i + 1]) / 2);
    width.push(d[i + 1] - d[i]);
    zmid.push((z[i] + z[i + 1]) / 2 - zbase);
    hover.push([p.power_w[i], p.grade_pct[i], p.speed_kmh[i], (z[i] + z[i + 1]) / 2]);
  }
  const step = (a) => a.concat([a[a.length - 1]]);
  const cp = data.rider.cp_w;
  const traces = [
    { type: "bar", x: mid, y: zmid, base: zbase, width: width, customdata: hover, name: "planned power",
      marker: { color: p.power_w, colorscale: "Portland", line: { width: 0 },
                colorbar: { title: { text: "power [W]" }, len: 0.38, y: 1, yanchor: "top", thickness: 14 } },
      hovertemplate: "%{x:.2f} km<br>elevation %{customdata[3]:.0f} m, grade %{customdata[1]:.1f} %" +
                     "<br>power %{customdata[0]:.0f} W, speed %{customdata[2]:.1f} km/h<extra></extra>" },
    { type: "scatter", mode: "lines", x: d, y: z, name: "elevation", line: { color: "#333", width: 1 },
      hoverinfo: "skip" },
    { type: "scatter", mode: "lines", x: d, y: step(p.power_w), yaxis: "y2", name: "power [W]",
      line: { shape: "hv", color: "#c0392b", width: 1.3 }, hovertemplate: "%{y:.0f} W<extra>power</extra>" },
    { type: "scatter", mode: "lines", x: [d[0], d[n]], y: [cp, cp], yaxis: "y2", name: "critical power",
      line: { dash: "dash", color: "#7f8c8d", width: 1 }, hoverinfo: "skip" },
    { type: "scatter", mode: "lines", x: d, y: step(p.speed_kmh), yaxis: "y3", name: "speed [km/h]",
      line: { shape: "hv", color: "#2471a3", width: 1.3 }, hovertemplate: "%{y:.1f} km/h<extra>speed</extra>" },
    { type: "scatter", mode: "lines", x: d, y: [0].concat(p.exertion), yaxis: "y4", name: "exertion",
      line: { color: "#7d3c98", width: 1.5 }, fill: "tozeroy", fillcolor: "rgba(125,60,152,0.12)",
      hovertemplate: "%{y:.3f}<extra>exertion</extra>" },
  ];
  const layout = {
    height: 720, margin: { l: 64, r: 20, t: 10, b: 46 }, showlegend: false, hovermode: "x",
    bargap: 0, plot_bgcolor: "#fff", paper_bgcolor: "#fff",
    xaxis: { title: { text: "distance [km]" }, anchor: "y4", range: [d[0], d[n]], showspikes: true,
             spikemode: "across", spikethickness: 1, spikecolor: "#999" },
    yaxis: { domain: [0.6, 1], title: { text: "elevation [m]" }, range: [zbase, zmax + 0.05 * (zmax - zbase)] },
    yaxis2: { domain: [0.41, 0.57], title: { text: "power [W]" }, rangemode: "tozero" },
    yaxis3: { domain: [0.22, 0.38], title: { text: "speed [km/h]" }, rangemode: "tozero" },
    yaxis4: { domain: [0, 0.19], title: { text: "exertion" }, range: [0, 1.05] },
  };
  if (typeof Plotly === "undefined") {
    $("plot").textContent = "plotly.js did not load: install the plotly Python package (pip install 'pacing[web]').";
    return;
  }
  Plotly.react("plot", traces, layout, { responsive: true, displaylogo: false });
}

function render(data) {
  const s = data.summary, c = data.course;
  $("result-title").textContent = `${c.name}: ${(c.length_m / 1000).toFixed(2)} km, ` +
    `${c.ascent_m.toFixed(0)} m of climbing, ${c.segments} segments; rider ${s.rider}; model ${s.model}; ` +
    `${METHOD_NAMES[s.method]}`;
  // what the cleaning of a GPS file did, and its warnings (parts of the file far apart, ...)
  const notes = [c.cleaning_line, ...(c.warnings || [])].filter(Boolean);
  $("course-notes").textContent = notes.join(" ");
  $("course-notes").hidden = notes.length === 0;
  $("summary-time-hms").textContent = s.time_hms;
  $("summary-time-s").textContent = s.total_time_s.toFixed(1);
  $("summary-gain-s").textContent = `${data.gain_s.toFixed(1)} s`;
  $("summary-gain-detail").textContent = `${data.gain_pct.toFixed(2)} % faster than constant ` +
    `${data.baseline.power_w.toFixed(0)} W (${data.baseline.time_hms})`;
  $("summary-avg-power").textContent = `${s.avg_power_w.toFixed(1)} W`;
  $("summary-final-exertion").textContent = s.final_exertion.toFixed(3);
  // the server keeps the files of recent solves within a byte budget; a solve too large for it has none
  const links = [["download-plan", "plan.csv"], ["download-segments", "segments.csv"],
                 ["download-summary", "summary.json"],
                 ...Object.entries(EXPORT_LINKS).map(([file, id]) => [id, file])];
  for (const [id, name] of links) {
    const url = data.downloads[name];
    if (url) $(id).href = url; else $(id).removeAttribute("href");
  }
  $("downloads-missing").hidden = Object.keys(data.downloads).length > 0;
  $("plan-title").textContent = PLAN_TITLES[data.plan_by] || "Power plan";
  $("export-ftp").textContent = `(ZWO and MRC in percent of FTP ${data.export.ftp_w.toFixed(0)} W)`;
  $("export-notes").textContent = data.export.notes.join(" ");
  $("export-notes").hidden = data.export.notes.length === 0;
  const t = data.targets;
  $("targets-kept").textContent = `Holding these ${t.sections} targets: ${hms(t.held_time_s)}, max exertion ` +
    `${t.held_max_exertion.toFixed(3)}; you keep ${t.held_gain_s.toFixed(0)} s of the optimum's ` +
    `${t.optimum_gain_s.toFixed(0)} s (${t.kept_pct.toFixed(1)} %).`;
  $("results").hidden = false;
  renderTable(data.plan_columns, data.plan);
  renderPlot(data);
  renderGainKept(data);
}

// What holding N targets keeps of the optimum's gain, with this plan marked.
function renderGainKept(data) {
  const rows = data.gain_kept || [], shown = rows.length > 0;
  for (const id of ["gain-kept-title", "gain-kept-hint"]) $(id).hidden = !shown;
  if (shown && data.downloads["targets.csv"]) $("download-targets").href = data.downloads["targets.csv"];
  else $("download-targets").removeAttribute("href");
  if (!shown || typeof Plotly === "undefined") { $("gain-kept").innerHTML = ""; return; }
  const t = data.targets;
  Plotly.react("gain-kept", [
    { type: "scatter", mode: "lines+markers", x: rows.map((r) => r.targets), y: rows.map((r) => r.kept_pct),
      name: "targets fitted to the optimum", hovertemplate: "%{x} targets: %{y:.1f} %<extra></extra>" },
    { type: "scatter", mode: "markers", x: [t.sections], y: [t.kept_pct], name: `this plan (${t.by})`,
      marker: { symbol: "square", size: 11, color: "#c0392b" } },
  ], { height: 320, margin: { t: 10, r: 10 }, xaxis: { type: "log", tickvals: [5, 10, 20, 50, 100, 200], title: { text: "number of targets held" } },
       yaxis: { title: { text: "gain kept [% of the optimum's]" }, range: [0, 105] },
       legend: { x: 1, xanchor: "right", y: 0.02 } }, { responsive: true, displaylogo: false });
}

async function submit(event) {
  event.preventDefault();
  const form = $("solve-form");
  checkRider();
  checkCourse();
  if (!form.reportValidity()) return;
  const body = new FormData();
  const method = document.querySelector('input[name="method"]:checked').value;
  body.append("method", method);
  body.append("preset", $("preset").value);
  for (const name of RIDER_FIELDS) body.append(name, $(name).value);
  body.append("model_preset", $("model_preset").value);
  for (const name of MODEL_FIELDS) body.append(name, $(name).value);
  body.append("plan", $("plan_by").value);
  if ($("targets").value !== "") body.append("targets", $("targets").value);
  // an empty export field means "the default" (FTP: the rider's critical power), so it is not sent
  for (const name of EXPORT_FIELDS) if ($(name).value !== "") body.append(name, $(name).value);
  if (source() === "upload") body.append("course_file", $("course-file").files[0]);
  else body.append("track", $("track").value);

  $("error").hidden = true;
  $("solve").disabled = true;
  const t0 = performance.now();
  $("status").textContent = `Solving with ${METHOD_NAMES[method]}…`;
  $("status").className = "busy";
  try {
    const response = await fetch("/api/solve", { method: "POST", body });
    let data;
    try {
      data = await response.json();
    } catch (e) {
      data = { error: `the server answered ${response.status} ${response.statusText}` };
    }
    if (!response.ok) {
      $("status").textContent = "";
      showError(data.error || `the server answered ${response.status}`);
      return;
    }
    render(data);
    $("status").textContent = `Solved in ${((performance.now() - t0) / 1000).toFixed(1)} s.`;
  } catch (e) {
    $("status").textContent = "";
    showError(`could not reach the server (${e.message})`);
  } finally {
    $("solve").disabled = false;
    $("status").className = "";
  }
}

$("preset").addEventListener("change", fillPreset);
$("model_preset").addEventListener("change", () => { fillModel(); syncMethod(); });
for (const name of MODEL_FIELDS) $(name).addEventListener("change", syncMethod);
for (const name of RIDER_FIELDS) $(name).addEventListener("input", checkRider);
$("course-file").addEventListener("change", () => {
  if ($("course-file").files.length) $("source-upload").checked = true;
  checkCourse();
});
for (const r of document.querySelectorAll('input[name="source"]')) r.addEventListener("change", checkCourse);
$("solve-form").addEventListener("submit", submit);
fillPreset();
fillModel();
syncMethod();
checkCourse();
document.body.dataset.ready = "1";
