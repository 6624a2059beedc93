// Foxglove's own client library (@foxglove/ws-protocol, the default subprotocol foxglove.websocket.v1) against the
// live view: what a Foxglove client built on it sees in `seconds` s, as one JSON line on stdout.
// usage: node client.js ws://127.0.0.1:PORT SECONDS
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const url = process.argv[2];
const seconds = Number(process.argv[3] || 6);
const report = { offered: [FoxgloveClient.SUPPORTED_SUBPROTOCOL], protocol: null, channels: [], states: 0, stamps: [],
  parameters: {}, statuses: [], errors: [], closed: false };
const ws = new WebSocket(url, report.offered);
ws.on("unexpected-response", (_req, res) => { report.errors.push(`HTTP ${res.statusCode}`); finish(); });
const client = new FoxgloveClient({ ws });
let stateSub = null;
const decoder = new TextDecoder();

client.on("open", () => { report.protocol = ws.protocol; });
client.on("error", (e) => report.errors.push(String(e && e.message ? e.message : e)));
client.on("close", () => { report.closed = true; });
client.on("advertise", (channels) => {
  for (const c of channels) {
    report.channels.push(c.topic);
    if (c.topic === "/trms/state" && stateSub === null) stateSub = client.subscribe(c.id);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  if (subscriptionId !== stateSub) return;
  report.states += 1;
  const m = JSON.parse(decoder.decode(data));
  if (report.stamps.length < 5 || report.states % 50 === 0) report.stamps.push(m.t);
});
client.on("parameterValues", ({ parameters, id }) => {
  report.parameters[id || "update"] = Object.fromEntries(parameters.map((p) => [p.name, p.value]));
});
client.on("status", (s) => report.statuses.push({ id: s.id || null, level: s.level, message: s.message }));

setTimeout(() => {
  client.setParameters([{ name: "/trms_pitch_controller.kp", value: 2.5 }], "ok");
  client.setParameters([{ name: "/trms_pitch_controller.lambda", value: 3.0 }], "bad");
  client.getParameters(["/trms_yaw_controller.kd"], "get");
}, Math.max(1000, (seconds - 3) * 1000));
setTimeout(finish, seconds * 1000);

function finish() {
  process.stdout.write(JSON.stringify(report) + "\n");
  try { client.close(); } catch (_e) { /* already closed */ }
  setTimeout(() => process.exit(0), 100);
}
