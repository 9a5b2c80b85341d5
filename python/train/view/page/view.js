// aerloc live view: draws what train.live_view streams (GET /events, Server-Sent Events) over the
// map (GET /map.jpg, GET /config.json). Positions arrive as metres east (e) and north (n) of the
// map's north-west corner. No library, nothing fetched from outside: the ground station may be
// offline.
"use strict";

const canvas = document.getElementById("canvas");
const context = canvas.getContext("2d");
const style = getComputedStyle(document.documentElement);
const colour = (name) => style.getPropertyValue(name).trim();
const COLOURS = { particle: colour("--particle"), estimate: colour("--estimate"),
                  odometry: colour("--odometry"), truth: colour("--truth") };
const STALE_S = 3;  // no message for this long: the panel says so

const flight = { pose: null, particles: null, tracks: { estimate: [], odometry: [], truth: [] } };
const camera = { scale: 1, e: 0, n: 0, fitted: false };
let config = null;
let mapImage = null;
let lastMessage = 0;
let drawPending = false;

function size() {
  const ratio = window.devicePixelRatio || 1;
  const width = canvas.clientWidth, height = canvas.clientHeight;
  if (canvas.width !== Math.round(width * ratio) || canvas.height !== Math.round(height * ratio)) {
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
  }
  context.setTransform(ratio, 0, 0, ratio, 0, 0);
  return [width, height];
}

function fit() {
  if (!config) return;
  const [width, height] = size();
  camera.scale = Math.min(width / config.width_m, height / config.height_m);
  camera.e = config.width_m / 2;
  camera.n = -config.height_m / 2;
  camera.fitted = true;
}

function screen(e, n) {
  const [width, height] = [canvas.clientWidth, canvas.clientHeight];
  return [width / 2 + (e - camera.e) * camera.scale, height / 2 - (n - camera.n) * camera.scale];
}

function polyline(points, strokeStyle, lineWidth, dash) {
  if (points.length < 2) return;
  context.beginPath();
  points.forEach(([e, n], i) => { const [x, y] = screen(e, n); i ? context.lineTo(x, y) : context.moveTo(x, y); });
  context.strokeStyle = strokeStyle;
  context.lineWidth = lineWidth;
  context.setLineDash(dash || []);
  context.stroke();
  context.setLineDash([]);
}

function converged(track) {
  // Runs of consecutive points [e, n, converged] flagged converged.
  const runs = [];
  let run = [];
  for (const point of track) {
    if (point[2]) { run.push(point); } else if (run.length) { runs.push(run); run = []; }
  }
  if (run.length) runs.push(run);
  return runs;
}

function marker(e, n, yaw, fill, radius) {
  // A white halo under the disc and its heading line keeps the estimate visible on the cloud.
  const [x, y] = screen(e, n);
  const [hx, hy] = [x + 3.5 * radius * Math.cos(yaw), y - 3.5 * radius * Math.sin(yaw)];  // forward axis, ENU yaw
  for (const [strokeStyle, lineWidth, grow] of [["white", 6, 2], [fill, 2.5, 0]]) {
    context.beginPath();
    context.moveTo(x, y);
    context.lineTo(hx, hy);
    context.strokeStyle = strokeStyle;
    context.lineWidth = lineWidth;
    context.stroke();
    context.beginPath();
    context.arc(x, y, radius + grow, 0, 2 * Math.PI);
    context.fillStyle = strokeStyle;
    context.fill();
  }
}

function draw() {
  drawPending = false;
  const [width, height] = size();
  context.fillStyle = "#222";
  context.fillRect(0, 0, width, height);
  if (!config) return;
  if (!camera.fitted) fit();
  if (mapImage) {
    const [x, y] = screen(0, 0);
    context.drawImage(mapImage, x, y, config.width_m * camera.scale, config.height_m * camera.scale);
  }
  polyline(flight.tracks.truth, COLOURS.truth, 2.5);
  polyline(flight.tracks.odometry, COLOURS.odometry, 2, [8, 5]);
  // The estimate's track is faint where the node did not flag it converged: a searching
  // filter's estimate jumps between hypotheses.
  context.globalAlpha = 0.3;
  polyline(flight.tracks.estimate, COLOURS.estimate, 1.5);
  context.globalAlpha = 1;
  converged(flight.tracks.estimate).forEach((run) => polyline(run, COLOURS.estimate, 2));
  if (flight.particles) {
    // Opaque 2×2 squares on whole pixels: the cloud's colour is exact, and its density is the
    // distribution (every drawn particle has the same weight, lcm_types/particles_t.lcm).
    context.fillStyle = COLOURS.particle;
    const { e, n } = flight.particles;
    for (let i = 0; i < e.length; i++) {
      const [x, y] = screen(e[i], n[i]);
      context.fillRect(Math.round(x) - 1, Math.round(y) - 1, 2, 2);
    }
  }
  const pose = flight.pose;
  if (pose && pose.truth) {
    const [x, y] = screen(pose.truth.e, pose.truth.n);
    context.beginPath();
    context.arc(x, y, 7, 0, 2 * Math.PI);
    context.strokeStyle = COLOURS.truth;
    context.lineWidth = 2.5;
    context.stroke();
  }
  if (pose) {
    if (pose.ellipse) {
      const [major, minor, angle] = pose.ellipse;
      const [x, y] = screen(pose.e, pose.n);
      for (const [strokeStyle, lineWidth] of [["white", 4.5], [COLOURS.estimate, 2]]) {
        context.beginPath();
        // Screen y points south: an angle counter-clockwise from east is -angle on the canvas.
        context.ellipse(x, y, Math.max(major * camera.scale, 1), Math.max(minor * camera.scale, 1), -angle, 0, 2 * Math.PI);
        context.strokeStyle = strokeStyle;
        context.lineWidth = lineWidth;
        context.stroke();
      }
    }
    marker(pose.e, pose.n, pose.yaw, COLOURS.estimate, 5);
  }
  // What is on screen, for tests and for a look from the browser's console.
  window.aerlocView = { map: Boolean(mapImage), poseUtime: pose ? pose.utime : null,
                        particlesUtime: flight.particles ? flight.particles.utime : null,
                        particles: flight.particles ? flight.particles.e.length : 0,
                        camera: { ...camera }, width, height };
}

function redraw() {
  if (!drawPending) { drawPending = true; requestAnimationFrame(draw); }
}

function text(id, value, className) {
  const cell = document.getElementById(id);
  cell.textContent = value;
  cell.className = className || "";
}

function degrees(radians) { return (radians * 180 / Math.PI).toFixed(1) + "°"; }

function panel() {
  const pose = flight.pose;
  if (!pose) return;
  text("state", pose.converged ? "converged" : "searching", pose.converged ? "ok" : "warn");
  text("time", new Date(pose.utime / 1000).toISOString().slice(11, 23) + " UTC");
  text("position", `${pose.e.toFixed(0)} m E, ${(-pose.n).toFixed(0)} m S of the map's corner`);
  const heading = ((90 - pose.yaw * 180 / Math.PI) % 360 + 360) % 360;
  text("yaw", `${degrees(pose.yaw)} (heading ${heading.toFixed(1)}°)`);
  text("ellipse", pose.ellipse ? `${pose.ellipse[0].toFixed(1)} × ${pose.ellipse[1].toFixed(1)} m` : "–");
  text("cluster", pose.cluster_weight === null ? "–" : pose.cluster_weight.toFixed(2));
  const drawn = flight.particles ? ` (${flight.particles.e.length} drawn)` : "";
  const neff = pose.effective_particles === null ? "" : `, Neff ${pose.effective_particles.toFixed(0)}`;
  text("particles", `${pose.particles}${neff}${drawn}`);
  text("error", pose.error_m === null ? "unknown" : `${pose.error_m.toFixed(1)} m`,
       pose.error_m === null ? "" : pose.error_m < 95 ? "ok" : "bad");
}

function follow() {
  if (document.getElementById("follow").checked && flight.pose) {
    camera.e = flight.pose.e;
    camera.n = flight.pose.n;
  }
}

function extend(track, point) {
  // As the server's tracks (train.live_view.Track): beyond the cap, every other point goes.
  track.push(point);
  if (track.length > config.track_max_points) {
    const halved = track.filter((_, i) => i % 2 === 0);
    track.length = 0;
    track.push(...halved);
  }
}

function received() {
  lastMessage = performance.now();
  follow();
  panel();
  redraw();
}

function connect() {
  const events = new EventSource("events");
  const link = document.getElementById("link");
  events.onopen = () => { link.textContent = "live"; link.className = "ok"; };
  events.onerror = () => { link.textContent = "reconnecting…"; link.className = "bad"; };
  events.addEventListener("history", (event) => {
    const history = JSON.parse(event.data);
    flight.pose = history.pose;
    flight.particles = history.particles;
    flight.tracks = history.tracks;
    received();
  });
  events.addEventListener("pose", (event) => {
    flight.pose = JSON.parse(event.data);
    if (flight.pose.track) extend(flight.tracks.estimate, flight.pose.track);
    if (flight.pose.truth && flight.pose.truth.track) extend(flight.tracks.truth, [flight.pose.truth.e, flight.pose.truth.n]);
    received();
  });
  events.addEventListener("particles", (event) => { flight.particles = JSON.parse(event.data); received(); });
  events.addEventListener("odometry", (event) => {
    const point = JSON.parse(event.data);
    extend(flight.tracks.odometry, [point.e, point.n]);
    received();
  });
}

setInterval(() => {
  const link = document.getElementById("link");
  if (link.className === "bad" || !lastMessage) return;
  const age = (performance.now() - lastMessage) / 1000;
  if (age > STALE_S) { link.textContent = `live, no message for ${age.toFixed(0)} s`; link.className = "warn"; }
  else { link.textContent = "live"; link.className = "ok"; }
}, 1000);

let drag = null;
canvas.addEventListener("mousedown", (event) => { drag = [event.clientX, event.clientY]; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", (event) => {
  if (!drag) return;
  camera.e -= (event.clientX - drag[0]) / camera.scale;
  camera.n += (event.clientY - drag[1]) / camera.scale;
  drag = [event.clientX, event.clientY];
  redraw();
});
canvas.addEventListener("wheel", (event) => {
  event.preventDefault();
  const rect = canvas.getBoundingClientRect();
  const [x, y] = [event.clientX - rect.left, event.clientY - rect.top];
  // Zoom about the cursor: the ground under it stays put.
  const e = camera.e + (x - rect.width / 2) / camera.scale, n = camera.n - (y - rect.height / 2) / camera.scale;
  camera.scale *= Math.exp(-event.deltaY * 0.0015);
  camera.e = e - (x - rect.width / 2) / camera.scale;
  camera.n = n + (y - rect.height / 2) / camera.scale;
  redraw();
}, { passive: false });
canvas.addEventListener("dblclick", () => { document.getElementById("follow").checked = false; fit(); redraw(); });
window.addEventListener("resize", () => { fit(); redraw(); });

fetch("config.json").then((response) => response.json()).then((loaded) => {
  config = loaded;
  document.getElementById("area").textContent = config.name;
  document.getElementById("ellipse-label").textContent = `${config.ellipse_sigmas}σ ellipse`;
  const image = new Image();
  image.onload = () => { mapImage = image; redraw(); };
  image.src = "map.jpg";
  fit();
  redraw();
  connect();
});
