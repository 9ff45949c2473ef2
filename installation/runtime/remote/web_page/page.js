// The technician's page: polls /page/state, fetches the preview, sends actions. The token
// (status.token) travels in the Authorization header of every request, never in a cookie, so
// another site cannot act through a visitor's browser. Every string from the server is put in
// with textContent, never as HTML: a clip may be named <script>.
"use strict";

const POLL_MS = 1000, PREVIEW_MS = 500;
const $ = (id) => document.getElementById(id);
let token = sessionStorage.getItem("vt-token") || "";
const thumbs = new Map();  // clip name + created -> object URL

function headers(extra) {
  const h = Object.assign({}, extra || {});
  if (token) h["Authorization"] = "Bearer " + token;
  return h;
}

async function request(path, options) {
  const answer = await fetch(path, Object.assign({cache: "no-store"}, options || {},
                                                 {headers: headers((options || {}).headers)}));
  if (answer.status === 401) {
    askToken();
    throw new Error("the token is missing or wrong");
  }
  return answer;
}

function askToken() {
  $("main").hidden = true;
  $("token-form").hidden = false;
  $("connection").textContent = "needs the token";
}

$("token-form").addEventListener("submit", (event) => {
  event.preventDefault();
  token = $("token").value.trim();
  sessionStorage.setItem("vt-token", token);
  $("token-form").hidden = true;
  poll();
});

function text(id, value) { $(id).textContent = value === null || value === undefined ? "–" : String(value); }

function row(cells) {
  const tr = document.createElement("tr");
  for (const [value, cls] of cells) {
    const td = document.createElement("td");
    td.textContent = value;
    if (cls) td.className = cls;
    tr.appendChild(td);
  }
  return tr;
}

function button(label, onClick) {
  const b = document.createElement("button");
  b.textContent = label;
  b.addEventListener("click", onClick);
  return b;
}

function show(state) {
  const s = state.status;
  $("main").hidden = false;
  $("connection").textContent = "connected " + s.now;
  text("clip", s.clip);
  text("regions", Array.isArray(s.regions) ? s.regions.join(", ") : s.regions);
  text("state", s.state + (state.paused ? " (paused)" : "") + (state.attract === false ? ", attract off" : ""));
  text("fps", typeof s.fps === "number" ? s.fps.toFixed(1) : s.fps);
  text("dropped", s.dropped_frames);
  text("uptime", Math.round(s.uptime_seconds) + " s");
  const parts = $("parts");
  parts.replaceChildren();
  for (const [name, p] of Object.entries(s.parts)) {
    parts.appendChild(row([["part " + name, ""], [p.state + (p.restarts ? ", " + p.restarts + " restarts" : ""),
                            p.state === "running" ? "good" : "bad"], ["since " + p.since, ""]]));
  }
  for (const [name, d] of Object.entries(s.devices)) {
    parts.appendChild(row([["device " + name, ""], [d.state, d.state === "ok" ? "good" : "bad"], [d.detail || "", ""]]));
  }
  const osc = state.osc;
  text("osc", osc ? "OSC: " + Object.entries(osc).map(([k, v]) => k + " " + v).join(", ") : "OSC: off");
  const errors = $("errors");
  errors.replaceChildren();
  for (const e of s.recent_errors.slice().reverse()) {
    const li = document.createElement("li");
    li.textContent = e.time + " " + e.part + ": " + e.message;
    errors.appendChild(li);
  }
  $("log").textContent = (state.log || []).join("\n");
  $("config").textContent = JSON.stringify(state.config || {}, null, 2);
  showLibrary(state.library || [], s.clip);
}

function showLibrary(clips, onScreen) {
  const list = $("library");
  list.replaceChildren();
  for (const c of clips) {
    const li = document.createElement("li");
    li.dataset.clip = c.name;
    const img = document.createElement("img");
    img.alt = "first frame of " + c.name;
    thumb(c, img);
    const label = document.createElement("span");
    label.className = "clip-name";
    label.textContent = c.name + (c.name === onScreen ? " (on screen)" : "") + (c.pinned ? " (pinned)" : "") + (c.ready ? "" : " (preparing)");
    const about = document.createElement("span");
    about.textContent = c.duration.toFixed(1) + " s from " + c.source + (c.note ? " - " + c.note : "");
    const path = "/clips/" + encodeURIComponent(c.name);
    li.append(img, label, about,
              button("Play now", () => act(path + "/play")),
              button(c.pinned ? "Unpin" : "Pin", () => act(path + "/pin", {on: !c.pinned})),
              confirmButton(c.name, () => act(path, undefined, "DELETE")));
    list.appendChild(li);
  }
}

let armed = {name: null, until: 0};  // survives the list being redrawn every poll
function confirmButton(name, onConfirm) {
  // a second tap within 3 s deletes: one stray tap on a phone does not
  const live = () => armed.name === name && Date.now() < armed.until;
  const b = button(live() ? "Really delete?" : "Delete", () => {
    if (live()) { armed = {name: null, until: 0}; onConfirm(); return; }
    armed = {name: name, until: Date.now() + 3000};
    b.textContent = "Really delete?";
  });
  return b;
}

async function thumb(clip, img) {
  const key = clip.name + "\u0000" + clip.created;
  if (!thumbs.has(key)) {
    try {
      const answer = await request("/clips/" + encodeURIComponent(clip.name) + "/thumb.jpg");
      if (!answer.ok) return;
      thumbs.set(key, URL.createObjectURL(await answer.blob()));
    } catch (e) { return; }
  }
  img.src = thumbs.get(key);
}

async function act(path, body, method) {
  try {
    const answer = await request(path, {method: method || "POST",
      headers: {"Content-Type": "application/json"}, body: body === undefined ? "{}" : JSON.stringify(body)});
    const data = await answer.json();
    $("message").textContent = answer.ok ? "done: " + JSON.stringify(data) : "refused: " + data.error;
    $("message").className = answer.ok ? "good" : "bad";
  } catch (e) {
    $("message").textContent = String(e.message || e);
    $("message").className = "bad";
  }
  poll();
}

for (const b of document.querySelectorAll("button[data-action]")) {
  b.addEventListener("click", () => act("/control/" + b.dataset.action,
                                        b.dataset.on === undefined ? undefined : {on: b.dataset.on === "true"}));
}

$("midi-learn").addEventListener("click",
                              () => act("/control/midi-learn/" + $("midi-target").value));

let polling = false;
async function poll() {
  if (polling) return;
  polling = true;
  try {
    const answer = await request("/page/state");
    if (answer.ok) show(await answer.json());
  } catch (e) {
    if ($("token-form").hidden) $("connection").textContent = "no answer: " + (e.message || e);
  } finally {
    polling = false;
  }
}

let previewUrl = null;
async function refreshPreview() {
  if ($("main").hidden) return;
  try {
    const answer = await request("/preview.jpg");
    if (!answer.ok) return;
    const url = URL.createObjectURL(await answer.blob());
    $("preview").src = url;
    if (previewUrl) URL.revokeObjectURL(previewUrl);
    previewUrl = url;
    $("preview").dataset.count = String(Number($("preview").dataset.count || 0) + 1);
  } catch (e) { /* the poll says what is wrong */ }
}

poll();
setInterval(poll, POLL_MS);
setInterval(refreshPreview, PREVIEW_MS);
