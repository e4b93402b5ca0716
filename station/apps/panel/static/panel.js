// The kilostation panel's page: every button sends an action over the websocket; the state,
// the log and the camera views come back on it, the same to every open tab.
"use strict";

const $ = (id) => document.getElementById(id);
const panel = {
  state: null,     // the session's state, as the server last sent it
  views: 0,        // camera views drawn
  lastView: null,  // the header of the last view drawn
  socket: null,
};
window.kilostationPanel = panel;  // for a person (or a test) looking from the console

const canvas = $("view");
const ctx = canvas.getContext("2d");
const TRACKER_COLOURS = { seen: "#3ddc84", predicted: "#ffb020", lost: "#ff5a4f", unseen: "#999" };
const KILOBOT_RADIUS_MM = 16.5;
const HEADING_MM = 45;  // station/apps/panel/view.py HEADING_MM

// ----- the websocket -----------------------------------------------------------------------
function connect() {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const socket = new WebSocket(`${scheme}://${location.host}/ws`);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => setLink("connected", "good");
  socket.onclose = () => {
    setLink("no link to the panel: retrying", "bad");
    setTimeout(connect, 1000);
  };
  socket.onmessage = (event) => {
    if (typeof event.data === "string") onMessage(JSON.parse(event.data));
    else onView(event.data);
  };
  panel.socket = socket;
}

function send(action) {
  if (panel.socket && panel.socket.readyState === WebSocket.OPEN) {
    panel.socket.send(JSON.stringify(action));
  }
}

function setLink(text, kind) {
  $("link").textContent = text;
  $("link").className = kind;
}

function onMessage(message) {
  if (message.type === "hello") {
    $("log").tBodies[0].replaceChildren();
    message.log.forEach(addLog);
    render(message.state);
  } else if (message.type === "state") {
    render(message.state);
  } else if (message.type === "log") {
    addLog(message.entry);
  }
}

// ----- the camera view ---------------------------------------------------------------------
let drawing = Promise.resolve();
let fpsWindow = [];

function onView(buffer) {
  const length = new DataView(buffer).getUint32(0);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, length)));
  const jpeg = new Blob([new Uint8Array(buffer, 4 + length)], { type: "image/jpeg" });
  drawing = drawing
    .then(() => createImageBitmap(jpeg))
    .then((bitmap) => draw(header, bitmap))
    .catch(() => {});
}

function draw(header, bitmap) {
  if (canvas.width !== header.width || canvas.height !== header.height) {
    canvas.width = header.width;
    canvas.height = header.height;
  }
  ctx.drawImage(bitmap, 0, 0);
  bitmap.close();
  header.robots.forEach(drawRobot);
  panel.views += 1;
  panel.lastView = header;
  const now = performance.now();
  fpsWindow.push(now);
  fpsWindow = fpsWindow.filter((t) => now - t < 2000);
  $("view-fps").textContent = (fpsWindow.length / 2).toFixed(1);
  $("lab-clock").textContent = header.t_s.toFixed(1);
  renderRobots(header.robots);
}

function robotColour(uid) {
  return `hsl(${(uid * 67) % 360}, 85%, 60%)`;
}

function drawRobot(robot) {
  if (!robot.px) return;
  const colour = robotColour(robot.uid);
  if (robot.trail.length > 1) {
    ctx.strokeStyle = colour;
    ctx.globalAlpha = 0.7;
    ctx.lineWidth = 2;
    ctx.beginPath();
    robot.trail.forEach(([x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
    ctx.stroke();
    ctx.globalAlpha = 1;
  }
  const [x, y] = robot.px;
  const headLength = robot.head ? Math.hypot(robot.head[0] - x, robot.head[1] - y) : 20;
  const radius = Math.max(5, (headLength * KILOBOT_RADIUS_MM) / HEADING_MM);
  ctx.lineWidth = 2.5;
  ctx.strokeStyle = TRACKER_COLOURS[robot.state] || "#fff";
  ctx.beginPath();
  ctx.arc(x, y, radius, 0, 2 * Math.PI);
  ctx.stroke();
  if (robot.led) {
    ctx.fillStyle = robot.led;
    ctx.beginPath();
    ctx.arc(x, y, radius / 3, 0, 2 * Math.PI);
    ctx.fill();
  }
  if (robot.head) {
    ctx.strokeStyle = colour;
    ctx.beginPath();
    ctx.moveTo(x, y);
    ctx.lineTo(robot.head[0], robot.head[1]);
    ctx.stroke();
  }
  const label = robot.program ? `${robot.uid} ${robot.program}` : `${robot.uid}`;
  ctx.font = "bold 13px system-ui, sans-serif";
  ctx.lineWidth = 3;
  ctx.strokeStyle = "#000c";
  ctx.strokeText(label, x + radius + 3, y - radius);
  ctx.fillStyle = "#fff";
  ctx.fillText(label, x + radius + 3, y - radius);
}

function renderRobots(robots) {
  const cells = (r) => [
    r.uid,
    r.mm ? r.mm[0].toFixed(0) : "–",
    r.mm ? r.mm[1].toFixed(0) : "–",
    r.deg === null ? "–" : r.deg.toFixed(0),
    r.state,
    r.program || "",
  ];
  const body = $("robots").tBodies[0];
  body.replaceChildren(
    ...robots.map((robot) => {
      const row = document.createElement("tr");
      row.dataset.uid = robot.uid;
      cells(robot).forEach((value) => {
        const cell = document.createElement("td");
        cell.textContent = value;
        row.appendChild(cell);
      });
      return row;
    }),
  );
}

// ----- the log -----------------------------------------------------------------------------
function addLog(entry) {
  const box = $("log-box");
  const atBottom = box.scrollTop + box.clientHeight >= box.scrollHeight - 4;
  const row = document.createElement("tr");
  row.className = entry.kind;
  const lab = entry.lab_s === null ? "" : `${entry.lab_s.toFixed(2)} s`;
  [["wall", entry.wall], ["lab", lab], ["kind", entry.kind], ["text", entry.text]].forEach(
    ([name, value]) => {
      const cell = document.createElement("td");
      cell.className = name;
      cell.textContent = value;
      row.appendChild(cell);
    },
  );
  $("log").tBodies[0].appendChild(row);
  if (atBottom) box.scrollTop = box.scrollHeight;
}

// ----- the state ---------------------------------------------------------------------------
function options(select, values, chosen) {
  const old = select.value;
  select.replaceChildren(
    ...values.map(([value, text]) => {
      const option = document.createElement("option");
      option.value = value;
      option.textContent = text;
      return option;
    }),
  );
  select.value = chosen ?? old;
}

function render(state) {
  const first = panel.state === null;
  panel.state = state;
  $("backend").textContent = state.description;
  const busy = state.busy !== null;
  const ready = state.connected && !busy;
  document.querySelectorAll("#commands button[data-command], #btn-send, #btn-upload, #btn-trial, #btn-match, #btn-calibrate")
    .forEach((button) => (button.disabled = !ready));
  $("btn-stop").disabled = !state.connected;
  $("btn-trial-stop").disabled = !(state.trial && state.trial.running);
  $("btn-led").disabled = !ready || !state.has_port;
  ["port-list", "port-text", "btn-ports", "btn-connect"].forEach((id) => ($(id).disabled = !state.has_port || busy));

  const ports = state.ports.map((p) => [p.device, p.ohc ? `${p.description} (OHC)` : p.description]);
  options($("port-list"), ports, state.port ?? undefined);
  const where = state.connected ? `connected on ${state.port ?? "no port (simulated)"}` : "not connected";
  $("connection-status").textContent = state.error ? `${where}: ${state.error}` : where;
  $("connection-status").className = state.error ? "small bad" : "small";
  if (first || $("program-list").options.length !== state.programs.length) {
    options($("program-list"), state.programs.map((name) => [name, name]), state.programs[0]);
  }
  $("trial-specs").replaceChildren(
    ...state.specs.map((path) => Object.assign(document.createElement("option"), { value: path })),
  );

  const broadcast = $("broadcast");
  if (state.broadcast) {
    const until = state.broadcast.until_lab_s;
    broadcast.textContent = `${state.broadcast.what} repeating` + (until === null ? " until Stop" : `, STOP at lab ${until.toFixed(1)} s`);
    broadcast.className = "busy";
  } else {
    broadcast.textContent = busy ? `busy: ${state.busy}` : "quiet";
    broadcast.className = busy ? "busy" : "quiet";
  }
  renderUpload(state.upload);
  renderTrial(state.trial);
  renderCalibration(state.calib);
}

function renderUpload(upload) {
  const bar = $("upload-progress");
  if (!upload) return;
  const total = upload.total;
  bar.max = total || 1;
  bar.value = upload.done ? bar.max : Math.min(upload.sent, bar.max);
  const steps = total === null ? `${upload.sent} steps` : `${upload.sent}/${total} steps`;
  const end = upload.done ? `, ended by ${upload.ended_by}: ${upload.passes_completed} complete passes` : "";
  $("upload-status").textContent = `${upload.program} (${upload.pages} pages): ${steps}${end}`;
}

function renderTrial(trial) {
  if (!trial) return;
  const bar = $("trial-progress");
  bar.max = trial.duration_s;
  bar.value = Math.min(trial.t_s, trial.duration_s);
  const simulating = trial.matched && trial.phase === "simulating";
  if (simulating) bar.value = Math.min(trial.sim_t_s, trial.duration_s);
  const how = trial.running ? (simulating ? `simulating ${trial.runs} runs` : "running")
    : trial.interrupted ? "stopped" : trial.error ? "failed" : "done";
  const error = trial.error ? ` (${trial.error})` : "";
  const t = simulating ? trial.sim_t_s : trial.t_s;
  const verdict = trial.headline ? `, matched trial: ${trial.headline.toUpperCase()}` : "";
  $("trial-status").textContent =
    `${how}: ${t.toFixed(1)} / ${trial.duration_s} lab s, ${trial.successes} successes${verdict}${error}; ${trial.out}`;
  const report = $("trial-report");
  report.hidden = !trial.report;
  if (trial.report) report.href = trial.report;
}

let dialogClosing = false;
function renderCalibration(calib) {
  const dialog = $("calib-dialog");
  if (calib.open && !dialog.open) {
    $("cal-uid").value = calib.uid;
    if (calib.turn_left) $("cal-left").value = calib.turn_left;
    if (calib.turn_right) $("cal-right").value = calib.turn_right;
    if (calib.straight_left) $("cal-straight-left").value = calib.straight_left;
    if (calib.straight_right) $("cal-straight-right").value = calib.straight_right;
    dialog.show();
  } else if (!calib.open && dialog.open) {
    dialogClosing = true;  // closed by the server (another tab, the safe stop): send nothing
    dialog.close();
  }
}

// ----- the buttons -------------------------------------------------------------------------
function timing() {
  return { duration_s: Number($("duration").value), keep: $("keep").checked };
}

document.querySelectorAll("#commands button[data-command]").forEach((button) => {
  button.addEventListener("click", () => send({ action: "command", name: button.dataset.command, ...timing() }));
});
$("btn-stop").addEventListener("click", () => send({ action: "stop" }));
$("btn-trial-stop").addEventListener("click", () => send({ action: "stop" }));
$("btn-led").addEventListener("click", () => send({ action: "led" }));
$("btn-ports").addEventListener("click", () => send({ action: "ports" }));
$("btn-connect").addEventListener("click", () => {
  const port = $("port-text").value.trim() || $("port-list").value;
  if (port) send({ action: "connect", port });
});
$("btn-send").addEventListener("click", () => {
  send({
    action: "message",
    type: Number($("msg-type").value),
    data: $("msg-data").value.trim(),
    single: $("msg-single").checked,
    ...timing(),
  });
});
$("btn-upload").addEventListener("click", async () => {
  const file = $("hex-file").files[0];
  const passes = Number($("passes").value);
  if (file) send({ action: "upload", hex_name: file.name, hex_text: await file.text(), passes });
  else send({ action: "upload", program: $("program-list").value, passes });
});
$("btn-trial").addEventListener("click", () => {
  const spec = $("trial-spec").value.trim();
  if (spec) send({ action: "trial_start", spec });
});
$("btn-match").addEventListener("click", () => {
  const spec = $("trial-spec").value.trim();
  if (spec) send({ action: "trial_start", spec, matched: true, runs: Number($("match-runs").value) });
});

// The calibration dialog: Test sends the row's CALIB mode, Save sends SAVE, Close sends WAKEUP.
function calibration(mode) {
  const value = (id) => Number($(id).value);
  return {
    action: "calib",
    mode,
    uid: value("cal-uid"),
    turn_left: value("cal-left"),
    turn_right: value("cal-right"),
    straight_left: value("cal-straight-left"),
    straight_right: value("cal-straight-right"),
    ...timing(),
  };
}
$("btn-calibrate").addEventListener("click", () => {
  send({ action: "calib_dialog", open: true });
  $("calib-dialog").show();
});
["uid", "left", "right", "straight"].forEach((mode) => {
  $(`cal-test-${mode}`).addEventListener("click", () => send(calibration(mode)));
});
$("cal-save").addEventListener("click", () => send(calibration("save")));
$("cal-close").addEventListener("click", () => $("calib-dialog").close());
$("calib-dialog").addEventListener("close", () => {
  if (!dialogClosing) send({ action: "calib_dialog", open: false, duration_s: timing().duration_s });
  dialogClosing = false;
});

connect();
