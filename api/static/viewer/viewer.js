// Sensorium viewer: plain JavaScript against the service's own API (no CDN, no build step).
// The choices (scene kinds, samplers, methods, output quantities, pipeline options, display kinds) come from
// GET /openapi.json, the sensor presets from GET /v1/sensors.  A capture runs as a job with progress when the
// service offers POST /v1/jobs, otherwise synchronously (POST /v1/captures).
"use strict";

const $ = (id) => document.getElementById(id);
let OPENAPI = null;
let lastResult = null;
let lastRequest = null;

function deref(s) {
  while (s && s.$ref) {
    s = OPENAPI.components.schemas[s.$ref.split("/").pop()];
  }
  return s || {};
}

function enumOf(s) {
  s = deref(s);
  if (s.enum) return s.enum;
  if (s.const !== undefined) return [s.const];
  for (const k of ["anyOf", "oneOf", "allOf"]) {
    if (s[k]) for (const x of s[k]) { const e = enumOf(x); if (e.length) return e; }
  }
  return [];
}

function variants(s) {
  // the members of a discriminated union: [{kind, schema}]
  s = deref(s);
  const list = s.oneOf || s.anyOf || [];
  const out = [];
  for (const m of list) {
    const ms = deref(m);
    if (ms.oneOf || ms.anyOf) { out.push(...variants(ms)); continue; }
    const kind = ms.properties && ms.properties.kind ? enumOf(ms.properties.kind)[0] : undefined;
    if (kind) out.push({ kind, schema: ms });
  }
  return out;
}

function defaultsOf(schema) {
  const o = {};
  for (const [k, p] of Object.entries(schema.properties || {})) {
    if (k === "kind") continue;
    if (p.default !== undefined && p.default !== null) o[k] = p.default;
  }
  return o;
}

function fill(select, values, selected) {
  select.innerHTML = "";
  for (const v of values) {
    const o = document.createElement("option");
    o.value = v; o.textContent = v;
    if (v === selected) o.selected = true;
    select.appendChild(o);
  }
}

function setStatus(text) { $("status").textContent = text; }

function showError(el, err) {
  el.hidden = false;
  el.textContent = typeof err === "string" ? err : JSON.stringify(err, null, 2);
}

async function postJSON(url, body) {
  const r = await fetch(url, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  const text = await r.text();
  let data = null;
  try { data = JSON.parse(text); } catch (e) { data = text; }
  if (!r.ok) throw { status: r.status, body: data };
  return { data, response: r };
}

async function postBlob(url, body) {
  const r = await fetch(url, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  if (!r.ok) throw { status: r.status, body: await r.text() };
  return r.blob();
}

// ------------------------------------------------------------------ capture form
const SCENES = {};
const SCENE_START = {
  slanted_edge: { angle_deg: 5, contrast: 0.5, mean_radiance: 1,
                  spectrum: { kind: "illuminant", name: "D65", luminance_cd_m2: 100 } },
  uniform: { radiance: 1, spectrum: { kind: "illuminant", name: "D65", luminance_cd_m2: 100 } },
  zone_plate: { k: 3e9, amplitude: 0.5, offset: 0.5, spectrum: { kind: "illuminant", name: "D65", luminance_cd_m2: 100 } },
};

function sceneTemplate(kind) {
  const start = SCENE_START[kind] || defaultsOf(SCENES[kind] || {});
  return JSON.stringify({ kind, ...start }, null, 1);
}

function buildRequest() {
  if ($("use-json").checked) return JSON.parse($("request-json").value);
  const scene = JSON.parse($("scene-json").value);
  const preset = $("sensor-preset").value;
  const sensor = preset === "ccd" ? { kind: "ccd" } : { preset };
  sensor.rows = parseInt($("sensor-rows").value, 10);
  sensor.columns = parseInt($("sensor-columns").value, 10);
  if ($("sensor-pitch").value) sensor.pitch_m = parseFloat($("sensor-pitch").value) * 1e-6;
  const req = {
    scene, sensor,
    exposure_s: parseFloat($("exposure").value),
    sampling: { sampler: $("sampler").value, samples_per_pixel: parseInt($("spp").value, 10),
                seed: parseInt($("seed").value, 10), method: $("method").value },
    output_quantity: $("quantity").value,
  };
  const ok = $("optics-kind").value;
  if (ok !== "none") {
    req.optics = { kind: ok, focal_length_m: parseFloat($("optics-f").value) * 1e-3,
                   f_number: parseFloat($("optics-n").value), scene_distance_m: parseFloat($("optics-scene").value) };
    if (ok === "thin_lens") req.optics.focus_distance_m = parseFloat($("optics-focus").value);
  }
  if (req.output_quantity === "rendered") req.pipeline = { demosaic: $("demosaic").value, output: $("pipe-output").value };
  return req;
}

function refreshRequest() {
  if ($("use-json").checked) return;
  try { $("request-json").value = JSON.stringify(buildRequest(), null, 1); } catch (e) { /* scene JSON being edited */ }
}

async function runJob(req) {
  // POST /v1/jobs, then poll the job for its progress until it ends
  const { data: job } = await postJSON("/v1/jobs", { kind: "capture", request: req });
  const bar = $("progress");
  bar.hidden = false;
  for (;;) {
    const r = await fetch("/v1/jobs/" + job.id);
    const view = await r.json();
    if (view.progress && typeof view.progress.fraction === "number") bar.value = view.progress.fraction;
    setStatus("job " + view.state + (view.progress && view.progress.fraction !== undefined
      ? " " + Math.round(100 * view.progress.fraction) + " %" : ""));
    if (view.state === "succeeded") break;
    if (view.state === "failed" || view.state === "cancelled") throw { status: 422, body: view.error || view };
    await new Promise((ok) => setTimeout(ok, 250));
  }
  bar.value = 1;
  const res = await fetch("/v1/jobs/" + job.id + "/result?format=json");
  if (!res.ok) throw { status: res.status, body: await res.text() };
  return res.json();
}

async function runCapture(ev) {
  ev.preventDefault();
  $("error").hidden = true;
  let req;
  try { req = buildRequest(); } catch (e) { showError($("error"), "the request is not valid JSON: " + e); return; }
  lastRequest = req;
  $("run").disabled = true;
  const t0 = performance.now();
  try {
    let result;
    if (OPENAPI.paths["/v1/jobs"]) {
      result = await runJob(req);
    } else {
      setStatus("capturing…");
      $("progress").hidden = false; $("progress").removeAttribute("value");
      result = (await postJSON("/v1/captures", req)).data;
    }
    lastResult = result;
    showPlan(result);
    setStatus("drawing…");
    const [pic, se] = await Promise.all([
      postBlob("/v1/captures?format=png&view=figure", req),
      postBlob("/v1/captures?format=png&view=std_error", req),
    ]);
    $("picture").src = URL.createObjectURL(pic);
    $("stderr").src = URL.createObjectURL(se);
    $("downloads").hidden = false;
    setStatus("done in " + ((performance.now() - t0) / 1000).toFixed(2) + " s");
  } catch (e) {
    showError($("error"), e.body || String(e));
    setStatus("error " + (e.status || ""));
  } finally {
    $("run").disabled = false;
    $("progress").hidden = true; $("progress").value = 0;
  }
}

function showPlan(result) {
  const plan = result.plan || {};
  const tbody = $("plan-table").querySelector("tbody");
  tbody.innerHTML = "";
  for (const [dim, d] of Object.entries(plan.dimensions || {})) {
    const tr = document.createElement("tr");
    tr.innerHTML = "<td></td><td></td><td></td>";
    tr.children[0].textContent = dim;
    tr.children[1].textContent = d.status;
    tr.children[1].className = "status-" + d.status;
    tr.children[2].textContent = d.reason;
    tbody.appendChild(tr);
  }
  const ul = $("warnings");
  ul.innerHTML = "";
  for (const w of plan.warnings || []) {
    const li = document.createElement("li");
    li.textContent = typeof w === "string" ? w : (w.code ? w.code + ": " : "") + (w.message || JSON.stringify(w));
    ul.appendChild(li);
  }
  const extra = [];
  if (plan.method) extra.push("method " + plan.method);
  if (plan.samples_per_pixel) extra.push(plan.samples_per_pixel + " samples per photosite");
  if (plan.replicates) extra.push(plan.replicates + " replicates");
  if (result.estimated_rmse !== undefined && result.estimated_rmse !== null) extra.push("estimated RMSE " + result.estimated_rmse.toPrecision(3) + " " + result.units);
  if (plan.pipeline) extra.push("pipeline: " + Object.keys(plan.pipeline).join(" → "));
  $("plan-extra").textContent = extra.join("; ") + (result.units ? " — units: " + result.units : "");
  const tt = $("timings").querySelector("tbody");
  tt.innerHTML = "";
  for (const [k, v] of Object.entries(result.timings_s || {})) {
    const tr = document.createElement("tr");
    tr.innerHTML = "<td></td><td></td>";
    tr.children[0].textContent = k;
    tr.children[1].textContent = Number(v).toFixed(4) + " s";
    tt.appendChild(tr);
  }
}

async function download(fmt, ev) {
  ev.preventDefault();
  if (!lastRequest) return;
  let blob;
  if (fmt === "json") blob = new Blob([JSON.stringify(lastResult)], { type: "application/json" });
  else blob = await postBlob("/v1/captures?format=" + fmt, lastRequest);
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = "capture." + fmt;
  document.body.appendChild(a); a.click(); a.remove();
}

// ------------------------------------------------------------------ display and retina views
async function runDisplay(ev) {
  ev.preventDefault();
  $("display-error").hidden = true;
  try {
    const body = { image: { values: JSON.parse($("display-image").value) }, display: { kind: $("display-kind").value },
                   oversampling: parseInt($("display-over").value, 10) };
    $("display-picture").src = URL.createObjectURL(await postBlob("/v1/displays?format=png", body));
  } catch (e) { showError($("display-error"), e.body || String(e)); }
}

async function runRetina(ev) {
  ev.preventDefault();
  $("retina-error").hidden = true;
  const f = parseFloat($("retina-field").value);
  try {
    const body = { scene: { kind: "grating", frequency_cycles_per_m: parseFloat($("retina-freq").value) },
                   sensor: { kind: "retina", field_deg: [f, f], center_ecc_deg: [parseFloat($("retina-ecc").value), 0] },
                   output_quantity: "isomerizations" };
    $("retina-picture").src = URL.createObjectURL(await postBlob("/v1/captures?format=png&view=figure", body));
  } catch (e) { showError($("retina-error"), e.body || String(e)); }
}

// ------------------------------------------------------------------ start
async function init() {
  OPENAPI = await (await fetch("/openapi.json")).json();
  const schemas = OPENAPI.components.schemas;
  const cap = schemas.CaptureRequest;
  for (const v of variants(cap.properties.scene)) SCENES[v.kind] = v.schema;
  fill($("scene-kind"), Object.keys(SCENES).filter((k) => k !== "mitsuba" && k !== "display"), "slanted_edge");
  $("scene-json").value = sceneTemplate("slanted_edge");
  const expDefault = deref(cap.properties.exposure_s).default;
  if (typeof expDefault === "number") $("exposure").value = expDefault;
  const sampling = deref(cap.properties.sampling);
  fill($("sampler"), enumOf(sampling.properties.sampler), "jittered");
  fill($("method"), enumOf(sampling.properties.method), "auto");
  const quantities = enumOf(cap.properties.output_quantity).filter((q) => !q.includes("isomerizations"));
  fill($("quantity"), quantities, quantities.includes("rendered") ? "rendered" : "dn");
  const pipe = schemas.PipelineSpec;
  fill($("demosaic"), pipe ? enumOf(pipe.properties.demosaic) : [], "malvar2004");
  fill($("pipe-output"), pipe ? enumOf(pipe.properties.output) : [], "srgb");
  const disp = schemas.DisplayRequest || schemas.DisplayRequestFields;
  if (disp) fill($("display-kind"), variants(disp.properties.display).map((v) => v.kind), "crt");
  const sensors = await (await fetch("/v1/sensors")).json();
  fill($("sensor-preset"), [...sensors.sensors.map((s) => s.name), "ccd"], "imx363");

  $("scene-kind").addEventListener("change", () => { $("scene-json").value = sceneTemplate($("scene-kind").value); refreshRequest(); });
  $("capture-form").addEventListener("input", refreshRequest);
  $("capture-form").addEventListener("change", refreshRequest);
  $("capture-form").addEventListener("submit", runCapture);
  $("display-form").addEventListener("submit", runDisplay);
  $("retina-form").addEventListener("submit", runRetina);
  for (const fmt of ["exr", "png", "json"]) $("dl-" + fmt).addEventListener("click", (ev) => download(fmt, ev));
  for (const b of document.querySelectorAll("nav .tab")) {
    b.addEventListener("click", () => {
      for (const x of document.querySelectorAll("nav .tab")) x.classList.toggle("active", x === b);
      for (const v of document.querySelectorAll(".view")) v.hidden = v.id !== "view-" + b.dataset.view;
    });
  }
  refreshRequest();
  setStatus("ready" + (OPENAPI.paths["/v1/jobs"] ? " (captures run as jobs)" : ""));
}

init().catch((e) => { setStatus("failed to load: " + e); });
