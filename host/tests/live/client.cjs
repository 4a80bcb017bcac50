// A headless viewer of `recd … --live`: Foxglove's own WebSocket protocol client
// (@foxglove/ws-protocol over `ws`), the messages decoded with the schemas the server advertises
// (@foxglove/rosmsg + rosmsg-serialization, as Foxglove decodes ros1 messages).
//
// usage: node client.cjs URL MODE TOPIC...
//   MODE read:  subscribe to TOPIC..., read until the server closes the connection (the run's
//               end), then print one JSON object on stdout: the server's capabilities, every
//               advertised channel, and per subscribed topic the count, the first and last
//               message time (ns, as strings) and the decoded messages' numeric fields
//               (`/plant`: piston_velocity_mps; `/firmware/status`: every field of the first).
//   MODE stall: subscribe, then stop reading the socket (a viewer that hangs); exit when the
//               server closes or after 120 s.
"use strict";
const WebSocket = require("ws");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg-serialization");

const [url, mode, ...topics] = process.argv.slice(2);
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const out = { capabilities: null, channels: [], topics: {}, times: 0, last_time_ns: null };
const subscriptions = new Map(); // subscription id -> { topic, decode }

client.on("serverInfo", (info) => {
  out.capabilities = info.capabilities;
});
client.on("advertise", (channels) => {
  for (const ch of channels) {
    out.channels.push({
      topic: ch.topic,
      encoding: ch.encoding,
      schemaName: ch.schemaName,
      schemaEncoding: ch.schemaEncoding,
    });
    if (!topics.includes(ch.topic)) continue;
    let decode;
    if (ch.encoding === "ros1") {
      const reader = new MessageReader(parse(ch.schema, { ros2: false }));
      decode = (bytes) => reader.readMessage(bytes);
    } else {
      decode = (bytes) => JSON.parse(new TextDecoder().decode(bytes));
    }
    const id = client.subscribe(ch.id);
    subscriptions.set(id, { topic: ch.topic, decode });
    out.topics[ch.topic] = { count: 0, first_ns: null, last_ns: null, values: [], first: null };
    if (mode === "stall" && subscriptions.size === topics.length) {
      // Subscribed to all: from now on nothing is read (the kernel's buffers fill, then the
      // server's queue for this client).
      setTimeout(() => ws._socket.pause(), 50);
    }
  }
});
client.on("time", (t) => {
  out.times += 1;
  out.last_time_ns = t.timestamp.toString();
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const sub = subscriptions.get(subscriptionId);
  if (!sub) return;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  const m = sub.decode(bytes);
  const t = out.topics[sub.topic];
  t.count += 1;
  if (t.first_ns === null) t.first_ns = timestamp.toString();
  t.last_ns = timestamp.toString();
  if (sub.topic === "/plant") t.values.push(m.piston_velocity_mps);
  if (t.first === null) t.first = m;
});
client.on("error", (e) => {
  process.stderr.write(`client: ${e && e.message ? e.message : e}\n`);
});
client.on("close", () => {
  process.stdout.write(JSON.stringify(out, (_, v) => (typeof v === "bigint" ? v.toString() : v)));
  process.exit(0);
});
// Not unref'd: a paused socket does not keep node running, this timer does.
setTimeout(() => {
  process.stderr.write("client: no end of the run in 120 s\n");
  process.exit(3);
}, 120000);
