// steradian explore: draws what /api/ computes. No physics here: every value comes from the server.
"use strict";

const COLOURS = ["#c0392b", "#2471a3", "#1e8449", "#7d3c98", "#b9770e"];
const state = {models: {}, values: {}, overlay: new Set(["blinn", "cooktorrance", "roughconductor"]), light: [0.4, 0.5], pending: {}};
const $ = (sel, root = document) => root.querySelector(sel);

// One request per panel at a time: a new one aborts the old (the server also drops stale work).
async function fetchPanel(panel, url) {
  if (state.pending[panel]) state.pending[panel].abort();
  const ctl = new AbortController();
  state.pending[panel] = ctl;
  try {
    const r = await fetch(url, {signal: ctl.signal});
    if (r.status === 204) return null;  // superseded by a newer request
    const body = await r.json();
    if (!r.ok) { status(body.error || ("HTTP " + r.status), true); return null; }
    status("ready");
    return body;
  } catch (e) {
    if (e.name !== "AbortError") status(String(e), true);
    return null;
  } finally {
    if (state.pending[panel] === ctl) delete state.pending[panel];
  }
}

function status(text, bad = false) {
  const s = $("#status");
  s.textContent = text;
  s.className = bad ? "bad" : "";
}

function modelQuery(model) {
  const q = new URLSearchParams({model});
  for (const p of state.models[model]) q.set(p.name, String(state.values[model][p.name]));
  return q;
}

// --- controls ---------------------------------------------------------------------------------------
function buildControls() {
  const select = $("select[name=model]"), select2 = $("select[name=model2]"), box = $("#params");
  const overlays = $(".overlays");
  for (const [model, params] of Object.entries(state.models)) {
    select.add(new Option(model, model));
    select2.add(new Option(model, model));
    state.values[model] = {};
    const fs = document.createElement("fieldset");
    fs.dataset.model = model;
    for (const p of params) {
      state.values[model][p.name] = p.default;
      fs.append(control(model, p));
    }
    box.append(fs);
    const lab = document.createElement("label");
    lab.innerHTML = `<input type="checkbox" name="overlay" value="${model}"> ${model}`;
    lab.firstChild.checked = state.overlay.has(model);
    lab.firstChild.addEventListener("change", (e) => {
      e.target.checked ? state.overlay.add(model) : state.overlay.delete(model);
      updateLobe();
    });
    overlays.append(lab);
  }
  select2.value = "roughconductor";
  select.addEventListener("change", () => { showModel(); updateAll(); });
  select2.addEventListener("change", () => updateSphere("b"));
  showModel();
}

function control(model, p) {
  const lab = document.createElement("label");
  lab.append(p.name + " ");
  let input;
  if (p.kind === "choice") {
    input = document.createElement("select");
    for (const c of p.choices) input.add(new Option(c, c));
    input.value = p.default;
  } else {
    input = document.createElement("input");
    if (p.kind === "bool") { input.type = "checkbox"; input.checked = p.default; }
    else { Object.assign(input, {type: "range", min: p.lo, max: p.hi, step: p.step}); input.value = p.default; }
  }
  input.name = p.name;
  const out = document.createElement("output");
  const show = () => { out.textContent = p.kind === "float" ? Number(input.value).toString() : ""; };
  show();
  input.addEventListener("input", () => {
    state.values[model][p.name] = p.kind === "bool" ? input.checked : (p.kind === "float" ? Number(input.value) : input.value);
    show();
    updateAll();
  });
  lab.append(input, " ", out);
  return lab;
}

function showModel() {
  const model = $("select[name=model]").value;
  for (const fs of document.querySelectorAll("#params fieldset")) fs.hidden = fs.dataset.model !== model;
}

function bindOutputs() {
  for (const out of document.querySelectorAll("output[data-for]")) {
    const input = out.closest("form").querySelector(`[name=${out.dataset.for}]`);
    const show = () => { out.textContent = input.value; };
    input.addEventListener("input", show);
    show();
  }
}

// --- lobe -------------------------------------------------------------------------------------------
function polarPath(thetaDeg, values, scale) {
  return values.map((v, i) => {
    const t = thetaDeg[i] * Math.PI / 180, r = 100 * Math.max(v ?? 0, 0) / scale;
    return (i ? "L" : "M") + (r * Math.sin(t)).toFixed(2) + " " + (-r * Math.cos(t)).toFixed(2);
  }).join(" ");
}

function drawPolar(svg, curves, key, thetaI) {
  const scale = Math.max(1e-30, ...curves.flatMap((c) => c.data[key].filter((v) => v !== null)));
  const ti = thetaI * Math.PI / 180;
  let s = `<path d="M-100 0 A100 100 0 0 1 100 0" class="grid"/><line x1="-100" y1="0" x2="100" y2="0" class="grid"/>`;
  s += `<line x1="0" y1="0" x2="${100 * Math.sin(ti)}" y2="${-100 * Math.cos(ti)}" class="wi"/>`;
  s += `<line x1="0" y1="0" x2="${-100 * Math.sin(ti)}" y2="${-100 * Math.cos(ti)}" class="mirror"/>`;
  curves.forEach((c, i) => {
    s += `<path d="${polarPath(c.data.theta_o, c.data[key], scale)}" stroke="${COLOURS[i % COLOURS.length]}" class="curve"/>`;
  });
  s += `<text x="-105" y="8" class="tick">max ${scale.toPrecision(3)}</text>`;
  svg.innerHTML = s;
}

async function updateLobe() {
  const model = $("select[name=model]").value, thetaI = $("input[name=theta_i]").value;
  const models = [model, ...[...state.overlay].filter((m) => m !== model)];
  const results = await Promise.all(models.map((m) => {
    const q = modelQuery(m);
    q.set("theta_i", thetaI);
    return fetchPanel("lobe:" + m, "/api/lobe?" + q);
  }));
  if (results[0] === null) return;
  const curves = models.map((m, i) => ({model: m, data: results[i]})).filter((c) => c.data);
  drawPolar($("#lobe-plot"), curves, "value", Number(thetaI));
  drawPolar($("#pdf-plot"), curves, "pdf", Number(thetaI));
  const main = results[0];
  $("#albedo").textContent = main.albedo === null ? "not finite" : main.albedo.toPrecision(5);
  $("#albedo-stderr").textContent = main.albedo_stderr === null ? "not finite" : main.albedo_stderr.toPrecision(2);
  $("#albedo-samples").textContent = String(main.albedo_samples);
  $("#legend").innerHTML = curves.map((c, i) =>
    `<span style="color:${COLOURS[i % COLOURS.length]}">&#9632; ${c.model}</span>`).join(" ");
  const a = main.atlas;
  $("#atlas").textContent = a ? `atlas cell ${a.cell.method}: chi-square p = ${a.chi2_p === null ? "none" : a.chi2_p.toPrecision(3)}`
    + ` (level ${a.level}): sampling ${a.passes ? "passes" : "fails"}` : "atlas: no cell at these parameters";
}

// --- pictures ---------------------------------------------------------------------------------------
function drawPicture(canvas, pic) {
  canvas.width = pic.width;
  canvas.height = pic.height;
  const bytes = Uint8Array.from(atob(pic.rgb), (ch) => ch.charCodeAt(0));
  const img = new ImageData(pic.width, pic.height);
  for (let i = 0, j = 0; i < bytes.length; i += 3, j += 4) {
    img.data[j] = bytes[i]; img.data[j + 1] = bytes[i + 1]; img.data[j + 2] = bytes[i + 2]; img.data[j + 3] = 255;
  }
  canvas.getContext("2d").putImageData(img, 0, 0);
}

function info(r) {
  const se = r.rel_stderr === null ? "n/a" : (100 * r.rel_stderr).toPrecision(2) + " %";
  return `${r.passes} passes, ${r.spp} spp, relative standard error ${se}`;
}

const timers = {};
async function updateSphere(slot, passes = 2) {
  clearTimeout(timers[slot]);
  const model = slot === "a" ? $("select[name=model]").value : $("select[name=model2]").value;
  const q = modelQuery(model);
  const form = $("#sphere");
  q.set("slot", slot); q.set("light", form.light.value); q.set("passes", passes);
  q.set("light_x", state.light[0].toFixed(3)); q.set("light_y", state.light[1].toFixed(3));
  q.set("exposure", form.exposure.value);
  const r = await fetchPanel("sphere:" + slot, "/api/sphere?" + q);
  if (!r) return;
  const canvas = $("#sphere-" + slot);
  drawPicture(canvas, r);
  canvas.dataset.passes = r.passes;
  $(`#sphere-${slot}-model`).textContent = model;
  $(`#sphere-${slot}-info`).textContent = info(r);
  if (!r.complete) timers[slot] = setTimeout(() => updateSphere(slot, r.passes * 2), 150);  // refine while idle
}

async function updateScene(passes = 2) {
  clearTimeout(timers.scene);
  const q = new URLSearchParams({passes, exposure: $("#sphere").exposure.value});
  const r = await fetchPanel("scene", "/api/scene?" + q);
  if (!r) return;
  drawPicture($("#scene-canvas"), r);
  $("#scene-info").textContent = info(r);
  if (!r.complete) timers.scene = setTimeout(() => updateScene(r.passes * 2), 300);
}

function dragLight(canvas) {
  const move = (e) => {
    if (!(e.buttons & 1)) return;
    const b = canvas.getBoundingClientRect();
    let x = 2 * (e.clientX - b.left) / b.width - 1, y = 1 - 2 * (e.clientY - b.top) / b.height;
    const r = Math.hypot(x, y);
    if (r > 0.999) { x *= 0.999 / r; y *= 0.999 / r; }
    state.light = [x, y];
    updateSphere("a"); updateSphere("b");
  };
  canvas.addEventListener("pointerdown", move);
  canvas.addEventListener("pointermove", move);
}

// --- shading ----------------------------------------------------------------------------------------
async function updateShading() {
  const segments = state.segments[Number($("#shading").segments.value)];
  $("#segments-label").textContent = `${segments} x ${segments / 2}`;
  const r = await fetchPanel("shading", "/api/shading?segments=" + segments);
  if (!r) return;
  const box = $("#shading-pictures");
  box.innerHTML = "";
  const add = (pic, caption) => {
    const fig = document.createElement("figure"), c = document.createElement("canvas");
    drawPicture(c, pic);
    fig.append(c);
    fig.insertAdjacentHTML("beforeend", `<figcaption>${caption}</figcaption>`);
    box.append(fig);
  };
  add(r.reference, "exact sphere");
  const rows = [];
  for (const [m, v] of Object.entries(r.methods)) {
    add(v.picture, `${m} (${r.triangles} triangles)`);
    add(v.error_map, `${m}: error`);
    rows.push(`<tr><td>${m}</td><td>${v.relative_rms.toPrecision(3)}</td><td>${v.peak_ratio.toPrecision(3)}</td></tr>`);
  }
  $("#shading-table tbody").innerHTML = rows.join("");
  $("#error-scale").textContent = (100 * r.error_scale) + " %";
}

// --- lights -----------------------------------------------------------------------------------------
async function updateLights() {
  const form = $("#lights");
  const att = [...form.querySelectorAll("[name=attenuation]")].map((i) => i.value).join(",");
  $("#attenuation-label").textContent = `(a, b, c) = (${att})`;
  const q = new URLSearchParams({light: form.emitter.value, exponent: form.exponent.value,
    cutoff_angle: form.cutoff_angle.value, attenuation: att});
  const r = await fetchPanel("lights", "/api/lights?" + q);
  if (!r) return;
  const peak = Math.max(1e-30, ...r.measured.filter((v) => v !== null), ...r.closed_form.filter((v) => v !== null));
  const X = (x) => 200 + 45 * x, Y = (e) => 150 - 140 * e / peak;
  let s = `<line x1="10" y1="150" x2="390" y2="150" class="grid"/><line x1="200" y1="150" x2="200" y2="5" class="grid"/>`;
  s += `<path class="curve" stroke="${COLOURS[1]}" d="${r.x.map((x, i) => (i ? "L" : "M") + X(x).toFixed(1) + " " + Y(r.measured[i]).toFixed(1)).join(" ")}"/>`;
  s += r.x.filter((_, i) => i % 4 === 0).map((x, k) =>
    `<circle cx="${X(x).toFixed(1)}" cy="${Y(r.closed_form[4 * k]).toFixed(1)}" r="1.6" fill="${COLOURS[0]}"/>`).join("");
  s += `<text x="12" y="14" class="tick">peak ${peak.toPrecision(3)} W/m2</text><text x="340" y="145" class="tick">x = 4 m</text>`;
  $("#lights-plot").innerHTML = s;
  $("#lights-diff").textContent = r.max_abs_diff_over_peak.toExponential(2);
  $("#lights-note").textContent = r.nonphysical ? "decay other than 1/r^2: non-physical" : "";
}

// --- start --------------------------------------------------------------------------------------------
function updateAll() {  // the sphere first: its quick picture is what a slider move waits for
  updateSphere("a");
  updateSphere("b");
  updateLobe();
}

async function start() {
  const info = await fetchPanel("models", "/api/models");
  if (!info) return;
  state.models = info.models;
  state.segments = info.segments;
  buildControls();
  bindOutputs();
  $("input[name=theta_i]").addEventListener("input", updateLobe);
  for (const n of ["light", "exposure"]) $("#sphere")[n].addEventListener("input", () => {
    updateSphere("a"); updateSphere("b"); if (info.scene) updateScene();
  });
  dragLight($("#sphere-a"));
  dragLight($("#sphere-b"));
  $("#shading").segments.addEventListener("input", updateShading);
  for (const el of $("#lights").elements) el.addEventListener("input", updateLights);
  for (const f of document.forms) f.addEventListener("submit", (e) => e.preventDefault());
  if (info.scene) { $("#scene-figure").hidden = false; $("#scene-name").textContent = info.scene; updateScene(); }
  updateAll();
  updateShading();
  updateLights();
}

start();
