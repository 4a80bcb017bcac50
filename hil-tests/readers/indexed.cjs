// Reads an MCAP file as Foxglove and Lichtblick read a local file: @mcap/core's
// McapIndexedReader (chunk indexes, message indexes), every message decoded by its schema
// (ros1msg through @foxglove/rosmsg + @foxglove/rosmsg-serialization, json by JSON.parse).
// Then reads the middle third of the run's time span again with readMessages({startTime,
// endTime}) and counts the messages of the full pass inside it.
// Usage: node indexed.cjs FILE.mcap [DUMP.jsonl] → one JSON line on stdout; any failure exits 1,
// naming it. With DUMP, every message decoded is also written there as a JSON line
// {topic, log_time_ns, message} (integers as numbers, byte arrays as arrays).
"use strict";
const fs = require("node:fs/promises");
const { McapIndexedReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { loadDecompressHandlers } = require("@mcap/support");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg-serialization");

async function main(file, dumpPath) {
  const dump = [];
  const handle = await fs.open(file, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers: await loadDecompressHandlers(),
    });
    const decoders = new Map();
    for (const [id, channel] of reader.channelsById) {
      const schema = reader.schemasById.get(channel.schemaId);
      if (schema && schema.encoding === "ros1msg") {
        const defs = parse(new TextDecoder().decode(schema.data), { ros2: false });
        const r = new MessageReader(defs);
        decoders.set(id, (data) => r.readMessage(data));
      } else if (channel.messageEncoding === "json") {
        decoders.set(id, (data) => JSON.parse(new TextDecoder().decode(data)));
      } else {
        throw new Error(`channel ${channel.topic}: no decoder for ${channel.messageEncoding}`);
      }
    }
    const perTopic = {};
    const times = [];
    let messages = 0;
    for await (const m of reader.readMessages()) {
      const channel = reader.channelsById.get(m.channelId);
      try {
        const message = decoders.get(m.channelId)(m.data);
        if (dumpPath) {
          dump.push(JSON.stringify({ topic: channel.topic, log_time_ns: String(m.logTime), message },
            (_, v) => (typeof v === "bigint" ? Number(v) : ArrayBuffer.isView(v) ? Array.from(v) : v)));
        }
      } catch (e) {
        throw new Error(`${channel.topic} at ${m.logTime} ns does not decode: ${e.message}`);
      }
      perTopic[channel.topic] = (perTopic[channel.topic] || 0) + 1;
      times.push(m.logTime);
      messages += 1;
    }
    if (messages === 0) throw new Error("no messages");
    let t0 = times[0], t1 = times[0];
    for (const t of times) { if (t < t0) t0 = t; if (t > t1) t1 = t; }
    const start = t0 + (t1 - t0) / 3n;
    const end = t0 + (2n * (t1 - t0)) / 3n;
    const expected = times.filter((t) => t >= start && t <= end).length;
    let inRange = 0;
    for await (const m of reader.readMessages({ startTime: start, endTime: end })) {
      if (m.logTime < start || m.logTime > end) {
        throw new Error(`readMessages(${start}..${end}) gave a message at ${m.logTime}`);
      }
      inRange += 1;
    }
    if (dumpPath) await fs.writeFile(dumpPath, dump.join("\n") + "\n");
    const stats = reader.statistics;
    process.stdout.write(JSON.stringify({
      messages,
      per_topic: perTopic,
      statistics_messages: stats ? Number(stats.messageCount) : null,
      chunks: reader.chunkIndexes.length,
      range: { start_ns: String(start), end_ns: String(end), messages: inRange, expected },
    }) + "\n");
  } finally {
    await handle.close();
  }
}

main(process.argv[2], process.argv[3]).catch((e) => {
  process.stderr.write(`indexed.cjs: ${process.argv[2]}: ${e.message}\n`);
  process.exit(1);
});
