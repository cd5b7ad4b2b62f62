// leather-warp studio: the form is built from /api/fields (the parameter declarations of
// leather_warp/params.py); a change is debounced, sent to /api/preview, and /api/status is polled
// for the progress and the newest variant.
"use strict";

const $ = (id) => document.getElementById(id);
const state = {
  fields: [], controls: new Map(), variant: 0, renderSpp: 0, pinned: 0, pinnedSpp: 0,
  exportJob: 0, timer: null, lastSent: "", lastJob: "",
};
const DEBOUNCE_MS = 150;

function niceStep(lo, hi, kind) {
  if (kind === "int") return 1;
  const raw = (hi - lo) / 200;
  return Math.pow(10, Math.floor(Math.log10(raw)));
}

function makeControl(f) {
  const wrap = document.createElement("div");
  wrap.className = "field";
  wrap.dataset.field = f.name;
  const label = document.createElement("label");
  label.htmlFor = "f-" + f.name;
  const human = f.name.replace(".", " ").replace(/_/g, " ");  // "crista alpha": what a screen reader says
  label.innerHTML = `${f.name.split(".").pop()} ` + (f.unit && f.unit !== "1" ? `<span class="unit">[${f.unit}]</span>` : "");
  label.title = f.help + "\nallowed: " + f.allowed;
  wrap.appendChild(label);
  let input, slider = null;
  if (f.kind === "enum" || (f.choices && f.choices.length)) {  // an enum, or a number of a few values (normal_bits)
    input = document.createElement("select");
    for (const c of f.choices) input.add(new Option(String(c), String(c)));
    wrap.classList.add("wide");
  } else if (f.kind === "bool") {
    input = document.createElement("input");
    input.type = "checkbox";
  } else if (f.kind === "pair" || f.kind === "str") {
    input = document.createElement("input");
    input.type = "text";
    input.spellcheck = false;
    wrap.classList.add("wide");
  } else {
    // text, not type=number: a number field hides what was typed ("abc" reads as "", "2,5" as 25),
    // so the server could not name it; readValue takes a decimal comma as a point
    input = document.createElement("input");
    input.type = "text";
    input.inputMode = f.kind === "int" ? "numeric" : "decimal";
    input.spellcheck = false;
    const bounded = f.lo !== null && f.hi !== null && (f.kind === "float" || f.hi - f.lo <= 1000);
    if (bounded) {
      slider = document.createElement("input");
      slider.type = "range";
      const step = niceStep(f.lo, f.hi, f.kind);
      // an open end is not allowed: the slider stops one step inside it
      slider.min = f.lo_open ? f.lo + step : f.lo; slider.max = f.hi_open ? f.hi - step : f.hi; slider.step = step;
      slider.name = f.name;
      slider.setAttribute("aria-label", human + " slider");
      wrap.appendChild(slider);
      slider.addEventListener("input", () => { input.value = slider.value; changed(); });
    } else {
      wrap.classList.add("wide");
    }
  }
  input.id = "f-" + f.name;
  input.name = f.name;
  input.title = f.help;
  input.setAttribute("aria-describedby", "e-" + f.name);
  wrap.appendChild(input);
  input.addEventListener(f.kind === "enum" || f.kind === "bool" ? "change" : "input", () => {
    const n = readValue(state.controls.get(f.name));
    if (slider && typeof n === "number") slider.value = n;
    changed();
  });
  const help = document.createElement("div");
  help.className = "help";
  help.textContent = f.help + " Allowed: " + f.allowed + ".";
  wrap.appendChild(help);
  const err = document.createElement("div");
  err.className = "field-error";
  err.id = "e-" + f.name;
  err.dataset.for = f.name;
  wrap.appendChild(err);
  state.controls.set(f.name, { f, input, slider, wrap, err });
  return wrap;
}

function setValue(name, value) {
  const c = state.controls.get(name);
  if (!c) return;
  if (c.f.kind === "bool") c.input.checked = !!value;
  else c.input.value = value;
  if (c.slider) c.slider.value = value;
}

function readValue(c) {
  const v = c.input.value;
  if (c.f.kind === "bool") return c.input.checked;
  if (c.f.kind === "int" || c.f.kind === "float") {
    const t = v.trim();
    const n = /^[-+]?\d*,\d+$/.test(t) ? t.replace(",", ".") : t;  // 2,5: a decimal comma
    // decimal numbers only (Number() also reads 0x1, Infinity, and 1e999 as Infinity, which JSON
    // sends as null): anything else goes as typed, and the server names it
    if (!/^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(n) || !isFinite(Number(n))) return v;
    return Number(n);
  }
  return v;
}

function formState() {
  const values = {};
  for (const [name, c] of state.controls) values[name] = readValue(c);
  return { preset: $("preset").value, values, preview_size: Number($("preview-size").value) };
}

function showErrors(errors, where) {
  for (const c of state.controls.values()) {
    c.err.textContent = ""; c.wrap.classList.remove("invalid"); c.input.removeAttribute("aria-invalid");
  }
  document.querySelectorAll('.field-error[data-for="export"]').forEach((e) => (e.textContent = ""));
  const fields = [];
  for (const [name, msg] of Object.entries(errors || {})) {
    const c = state.controls.get(name);
    if (c) {
      c.err.textContent = msg; c.wrap.classList.add("invalid"); c.input.setAttribute("aria-invalid", "true");
      const section = c.wrap.closest("details");
      if (section) section.open = true;  // a mistake in a closed section shows
      fields.push(name);
    } else {
      const e = document.querySelector(`.field-error[data-for="${name}"]`) || document.querySelector('.field-error[data-for="export"]');
      e.textContent = msg;
    }
  }
  if (where === "export" && fields.length) {  // the button's own line says why nothing was exported
    document.querySelector('.field-error[data-for="export"]').textContent =
      `not exported: ${fields.join(", ")} ${fields.length === 1 ? "is" : "are"} not allowed (marked in the form)`;
  }
}

function changed() {
  clearTimeout(state.timer);
  state.timer = setTimeout(sendPreview, DEBOUNCE_MS);
}

async function post(url, body) {
  const r = await fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body || {}) });
  return { status: r.status, data: await r.json().catch(() => ({})) };
}

async function sendPreview() {
  const body = formState();
  const key = JSON.stringify(body);
  if (key === state.lastSent) { showErrors({}); return; }  // back to what is shown
  const { status, data } = await post("/api/preview", body);
  if (status === 422) { showErrors(data.errors); return; }
  state.lastSent = key;
  showErrors({});
}

async function loadPreset(name) {
  const values = await (await fetch("/api/preset/" + encodeURIComponent(name))).json();
  for (const [k, v] of Object.entries(values)) setValue(k, v);
  $("preset-description").textContent = state.presets[name] || "";
  state.lastSent = "";
  sendPreview();
}

function url(id, name) { return `/api/variant/${id}/${name}`; }

async function showVariant(v) {
  state.variant = v.id;
  state.renderSpp = 0;  // the last render stays until this variant's first pass is there
  const before = $("render").dataset.variant;
  if (before && before !== String(v.id)) {  // say so: the caption would name the old render's samples
    $("render-caption").textContent = v.id < 0
      ? `close-up of variant ${before} (a draft of variant ${-v.id} is shown; its close-up comes once it settles)`
      : `close-up of variant ${before} (variant ${v.id} is being rendered)`;
  }

  const tile = $("preview-tile");
  tile.style.backgroundImage = `url(${url(v.id, "preview.png")})`;
  tile.dataset.variant = v.id;
  $("map-height").src = url(v.id, "height.png");
  $("map-normal").src = url(v.id, "normal.png");
  $("map-basecolor").src = url(v.id, "basecolor.png");
  const s = await (await fetch(url(v.id, "stats"))).json();
  if (s.detail) return;
  plotBars($("plot-corners"), Object.keys(s.corners), Object.values(s.corners), (k) => k);
  const e = s.area_ratio.edges;
  plotBars($("plot-area"), e.slice(0, -1).map((x, i) => ((x + e[i + 1]) / 2).toFixed(2)), s.area_ratio.counts, null, 5);
  $("stats-numbers").textContent =
    `cells        ${s.cells}\nMoran's I    ${s.morans_i.toFixed(3)}\nA/A0 mean    ${s.area_ratio.mean.toFixed(3)}\n` +
    `A/A0 p5      ${s.area_ratio.p5.toFixed(3)}\nA/A0 p95     ${s.area_ratio.p95.toFixed(3)}\n` +
    `steps        ${s.steps}${s.converged ? "" : " (limit)"}\nresidual     ${s.residual.toExponential(1)}\n` +
    `domain       ${s.domain}\nmap          ${s.map_shape[1]}×${s.map_shape[0]}\n` +
    `growth       ${s.seconds.growth.toFixed(2)} s\nmaps         ${s.seconds.maps.toFixed(2)} s`;
  $("variant-info").textContent = (v.id < 0 ? `draft of variant ${-v.id} (the growth is still settling)` : `variant ${v.id}`)
    + (state.pinned ? ` — A is variant ${state.pinned}` : "");
  tile.dataset.draft = v.id < 0 ? "1" : "0";
  $("pin").disabled = v.id < 0;  // a draft is replaced in a moment
  updateAB();
}

function plotBars(svg, labels, counts, fmt, every) {
  const W = 300, H = 160, pad = 18, n = counts.length, top = Math.max(1, ...counts);
  const bw = (W - 2 * pad) / n;
  let out = "";
  counts.forEach((c, i) => {
    const h = (H - 2 * pad) * c / top;
    out += `<rect class="bar" x="${pad + i * bw + 1}" y="${H - pad - h}" width="${Math.max(1, bw - 2)}" height="${h}"><title>${labels[i]}: ${c}</title></rect>`;
    if (!every || i % every === 0) out += `<text x="${pad + (i + 0.5) * bw}" y="${H - 5}" text-anchor="middle">${labels[i]}</text>`;
  });
  out += `<text x="${pad}" y="11">${top}</text>`;
  svg.innerHTML = out;
}

function updateAB() {
  const on = state.pinned && state.pinned !== state.variant;
  $("ab").hidden = !state.pinned;
  if (!state.pinned) return;
  const map = $("compare-map").value;
  const bust = map === "render.png" ? `?spp=${state.renderSpp}` : "";
  $("ab-b").src = url(state.variant, map) + bust;
  const render = map === "render.png";  // the sample counts: a noisier side is not another material
  const spp = (n) => (render ? (n ? `, ${n} spp` : ", not rendered yet") : "");
  $("ab-a-label").textContent = `A: variant ${state.pinned}${spp(state.pinnedSpp)}`;
  $("ab-b-label").textContent = on ? `B: variant ${state.variant}${spp(state.renderSpp)}` : "B: change a control";
  $("ab-a").src = url(state.pinned, map) + (render ? `?pinned=${state.pinnedSpp}` : "");
}

async function poll() {
  try {
    const s = await (await fetch("/api/status")).json();
    $("job-state").textContent = s.state === "idle" ? "idle" : `${s.kind} ${s.state}`;
    $("job-state").dataset.state = s.state;
    $("job-stage").textContent = s.state === "failed" ? s.message : s.stage;
    $("job-stage").title = s.state === "failed" ? s.message : "";  // the whole line, where it is cut
    const jobKey = `${s.id}:${s.state}`;
    if (s.kind === "preview" && (s.state === "failed" || s.state === "cancelled") && jobKey !== state.lastJob) {
      state.lastSent = "";  // the same values again run again
      const named = s.state === "failed" && /^([a-z_]+\.[a-z_]+|seed) = /.exec(s.message || "");
      if (named && state.controls.has(named[1])) showErrors({ [named[1]]: s.message });
    }
    state.lastJob = jobKey;
    fitHeader();
    $("job-progress").value = s.state === "running" ? s.progress : (s.state === "done" ? 1 : 0);
    if (s.state === "running" && s.kind === "export") $("job-progress").removeAttribute("value");
    if (s.variant && s.variant.id !== state.variant) await showVariant(s.variant);
    if (s.variant && s.variant.id === state.variant && s.variant.render_spp > 0 && s.variant.render_spp !== state.renderSpp) {
      state.renderSpp = s.variant.render_spp;
      if (state.pinned === state.variant) state.pinnedSpp = state.renderSpp;  // A's render as it improves
      $("render").src = url(state.variant, "render.png") + `?spp=${state.renderSpp}`;
      $("render").dataset.spp = state.renderSpp;
      $("render").dataset.variant = state.variant;
      // where the preview's texels cover more than a pixel here, the caption says so (the steps
      // along the grooves are the texels, not the leather) and which size renders them smooth
      const note = s.variant.render_note ? ` (${s.variant.render_note})` : "";
      $("render-caption").textContent = `close-up on the instrument panel, variant ${state.variant}, ${state.renderSpp} spp${note}`;
      updateAB();
    }
    // after a failed or cancelled preview the maps shown are an earlier variant's, not the form's
    const stale = s.kind === "preview" && (s.state === "failed" || s.state === "cancelled");
    $("maps").classList.toggle("stale", stale);
    if (stale) $("maps").title = `these maps are variant ${state.variant}'s: the preview of the form's values ${s.state}`;
    else $("maps").removeAttribute("title");
    const ex = s.last_export;
    if (state.exportJob && ex && ex.id === state.exportJob) {
      state.exportJob = 0;
      $("export-button").disabled = false;
      if (ex.state === "done") {
        const r = ex.result;
        $("export-folder").textContent = r.folder;
        $("export-files").textContent = r.files.join(", ");
        $("export-command").textContent = r.command;
        $("export-toml").textContent = r.params_toml;
        $("export-result").hidden = false;
        $("export-result").dataset.folder = r.folder;
      } else {
        showErrors({ export: ex.message || ex.state });
      }
    }
  } catch (e) { /* the server restarts or is gone: try again */ }
  setTimeout(poll, 150);
}

function fitHeader() {  // the panel below a header that wraps on a narrow window starts under it
  document.documentElement.style.setProperty("--header", document.querySelector("header").offsetHeight + "px");
}

async function init() {
  fitHeader();
  window.addEventListener("resize", fitHeader);
  const meta = await (await fetch("/api/fields")).json();
  state.presets = meta.presets;
  if (!meta.render) {  // --no-render: no close-up to show or compare
    $("render").closest("figure").hidden = true;
    $("compare-map").querySelector('option[value="render.png"]').remove();
  }
  $("root").textContent = meta.root;
  for (const [name, text] of Object.entries(meta.presets)) $("preset").add(new Option(name, name, false, name === "default"));
  for (const size of meta.preview_sizes) $("preview-size").add(new Option(`${size}²`, size, false, size === 512));
  const aside = $("controls");
  const sections = new Map();
  for (const f of meta.fields) {
    const sec = f.section || "seed";
    if (!sections.has(sec)) {
      const d = document.createElement("details");
      d.className = "section";
      d.open = ["seed", "crista", "sulcus", "color"].includes(sec);
      d.innerHTML = `<summary>${sec}</summary>`;
      sections.set(sec, d);
      aside.appendChild(d);
    }
    sections.get(sec).appendChild(makeControl(f));
  }
  $("preset").addEventListener("change", () => loadPreset($("preset").value));
  $("preview-size").addEventListener("change", changed);
  $("cancel").addEventListener("click", () => post("/api/cancel"));
  $("pin").addEventListener("click", async () => {
    if (!state.variant) return;
    const { status } = await post(`/api/pin/${state.variant}`);
    if (status === 200) {
      state.pinned = state.variant; state.pinnedSpp = state.renderSpp; $("unpin").hidden = false; updateAB();
    }
  });
  $("unpin").addEventListener("click", () => { state.pinned = 0; $("unpin").hidden = true; updateAB(); });
  $("compare-map").addEventListener("change", updateAB);
  $("ab-split").addEventListener("input", () => {
    const p = $("ab-split").value;
    $("ab-a-clip").style.clipPath = `inset(0 ${100 - p}% 0 0)`;
    $("ab-line").style.left = p + "%";
  });
  $("export-button").addEventListener("click", async () => {
    if (state.exportJob) return;  // one export at a time from this page (a double click)
    $("export-button").disabled = true;
    $("export-result").hidden = true;
    const body = { ...formState(), name: $("export-name").value, replace: $("export-replace").checked };
    const { status, data } = await post("/api/export", body);
    if (status === 422) { showErrors(data.errors, "export"); $("export-button").disabled = false; return; }
    showErrors({});
    state.exportJob = data.job;
  });
  $("export-name").addEventListener("keydown", (e) => { if (e.key === "Enter") $("export-button").click(); });
  document.addEventListener("keydown", (e) => {  // Escape stops the running job, as the Cancel button
    if (e.key === "Escape" && $("job-state").dataset.state === "running") post("/api/cancel");
  });
  if (meta.current) {  // a reloaded page: the form this session shows, not the preset's defaults
    $("preset").value = meta.current.preset;
    $("preview-size").value = meta.current.preview_size;
    for (const [k, v] of Object.entries(meta.current.values)) setValue(k, v);
    $("preset-description").textContent = state.presets[meta.current.preset] || "";
    state.lastSent = "";
    sendPreview();  // the same form: the server answers with the job it already has
  } else if (meta.start) {  // leather-warp studio --config FILE: the form starts from that file
    for (const [k, v] of Object.entries(meta.start.values)) setValue(k, v);
    $("preset-description").textContent = "from " + meta.start.name;
    state.lastSent = "";
    sendPreview();
  } else {
    await loadPreset("default");
  }
  poll();
}

init();
