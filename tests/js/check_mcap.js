// An independent reader of eatrun's log.mcap: the TypeScript MCAP library (@mcap/core) with
// fzstd for the zstd chunks. Used by tests/test_mcap_independent.py.
//
//   node check_mcap.js FILE.mcap [FILE.mcap ...]
//
// For each file it prints one JSON line with what it read through the indexed reader
// (summary, chunk indexes, message indexes, CRCs validated) and, as a cross-check, the
// stream reader (every record in file order, CRCs validated):
//   {file, profile, library, statistics, channels: {topic: {schema, schemaEncoding,
//    messageEncoding, count}}, streamedMessages, chunkCount, columns: {topic: {field: [...]}},
//    logTimes: {topic: [first, last]}, nonfinite: {topic: n}, events: [...], metrics: {...},
//    metadata: {name: {key: value}}, attachments: {name: text}}
// Every message is parsed with JSON.parse; the per-sample topics come back as columns.
// Any inconsistency (log time going backwards, a message whose log time differs from its
// publish time, a count that disagrees with the statistics) exits 1 with the reason.
//
// Channels whose schema is one of Foxglove's (name "foxglove.X") are checked against the JSON
// Schema that Foxglove publishes in the npm package @foxglove/schemas (@foxglove/schemas/jsonschema,
// export X): the result's foxglove: {topic: {schema, publishedSchema (the log's schema equals the
// published one), messages, errors: [the first few messages that do not conform, with why]}}. A
// message conforms when every field the schema requires is there, every field it has is one the
// schema defines (no invented fields), and types, enums (oneOf of consts) and bounds hold, all the
// way down. The checker is written here (a few lines below), independent of eatrun's Python side.
"use strict";
const fs = require("fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const fzstd = require("fzstd");
const foxgloveSchemas = require("@foxglove/schemas/jsonschema");

function sameJson(a, b) {
  if (Array.isArray(a) !== Array.isArray(b) || typeof a !== typeof b) return false;
  if (a === null || b === null || typeof a !== "object") return a === b;
  const ka = Object.keys(a), kb = Object.keys(b);
  return ka.length === kb.length && ka.every((k) => Object.prototype.hasOwnProperty.call(b, k) && sameJson(a[k], b[k]));
}

// What is wrong with value v against the (Foxglove) JSON Schema s, at path p; [] if nothing.
function conform(v, s, p) {
  const errs = [];
  if (s.oneOf) {
    if (!s.oneOf.some((alt) => alt.const === v)) errs.push(`${p}: ${JSON.stringify(v)} is none of ${s.oneOf.map((a) => a.const)}`);
    return errs;
  }
  const t = s.type;
  const kind = Array.isArray(v) ? "array" : v === null ? "null" : Number.isInteger(v) ? "integer" : typeof v;
  const ok = t === undefined || t === kind || (t === "number" && kind === "integer");
  if (!ok) return [`${p}: ${kind} where the schema has ${t}`];
  if ((t === "number" || t === "integer") && !Number.isFinite(v)) errs.push(`${p}: not finite`);
  if (s.minimum !== undefined && v < s.minimum) errs.push(`${p}: ${v} < minimum ${s.minimum}`);
  if (s.maximum !== undefined && v > s.maximum) errs.push(`${p}: ${v} > maximum ${s.maximum}`);
  if (t === "object") {
    const props = s.properties || {};
    for (const k of s.required || []) if (!(k in v)) errs.push(`${p}: required field ${k} missing`);
    for (const [k, x] of Object.entries(v)) {
      if (!(k in props)) errs.push(`${p}: field ${k} is not in ${s.title || "the schema"}`);
      else errs.push(...conform(x, props[k], `${p}.${k}`));
    }
  }
  if (t === "array" && s.items) v.forEach((x, i) => errs.push(...conform(x, s.items, `${p}[${i}]`)));
  return errs;
}

const decompressHandlers = {
  zstd: (buffer, decompressedSize) => fzstd.decompress(buffer, new Uint8Array(Number(decompressedSize))),
};
const decoder = new TextDecoder("utf-8", { fatal: true });
const SAMPLE_TOPICS = new Set(["/state", "/reference", "/input", "/error", "/tracking", "/perturbation"]);

function fail(file, why) {
  throw new Error(`${file}: ${why}`);
}

async function check(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const readable = {
    size: async () => BigInt(bytes.length),
    read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const stats = reader.statistics;
  if (!stats) fail(file, "no Statistics record in the summary");
  const channels = {};
  for (const ch of reader.channelsById.values()) {
    const schema = reader.schemasById.get(ch.schemaId);
    if (!schema) fail(file, `channel ${ch.topic} has no schema`);
    JSON.parse(decoder.decode(schema.data)); // the schema itself is JSON
    channels[ch.topic] = { schema: schema.name, schemaEncoding: schema.encoding,
                           messageEncoding: ch.messageEncoding, count: 0 };
  }
  const foxglove = {};
  for (const ch of reader.channelsById.values()) {
    const schema = reader.schemasById.get(ch.schemaId);
    if (!schema.name.startsWith("foxglove.")) continue;
    const published = foxgloveSchemas[schema.name.slice("foxglove.".length)];
    if (!published) fail(file, `${ch.topic}: ${schema.name} is not a schema @foxglove/schemas publishes`);
    foxglove[ch.topic] = { schema: schema.name, publishedSchema: sameJson(JSON.parse(decoder.decode(schema.data)), published),
                           messages: 0, errors: [], published };
  }
  const columns = {};
  const logTimes = {};
  const nonfinite = {};
  const events = [];
  let metrics = null;
  let last = -1n;
  let total = 0;
  for await (const msg of reader.readMessages({ validateCrcs: true })) {
    const ch = reader.channelsById.get(msg.channelId);
    if (msg.logTime < last) fail(file, `log time goes backwards at ${ch.topic} ${msg.logTime}`);
    if (msg.logTime !== msg.publishTime) fail(file, `log time != publish time at ${ch.topic} ${msg.logTime}`);
    last = msg.logTime;
    total++;
    channels[ch.topic].count++;
    const d = JSON.parse(decoder.decode(msg.data));
    const fx = foxglove[ch.topic];
    if (fx) {
      fx.messages++;
      const errs = conform(d, fx.published, ch.topic);
      if (errs.length && fx.errors.length < 5) fx.errors.push({ logTime: msg.logTime.toString(), errors: errs.slice(0, 5) });
    }
    const lt = logTimes[ch.topic] ?? (logTimes[ch.topic] = [msg.logTime.toString(), null]);
    lt[1] = msg.logTime.toString();
    if (SAMPLE_TOPICS.has(ch.topic)) {
      const cols = columns[ch.topic] ?? (columns[ch.topic] = {});
      for (const [k, v] of Object.entries(d)) {
        if (k === "nonfinite") { nonfinite[ch.topic] = (nonfinite[ch.topic] ?? 0) + 1; continue; }
        (cols[k] ?? (cols[k] = [])).push(v);
      }
    } else if (ch.topic === "/events") {
      events.push({ logTime: msg.logTime.toString(), ...d });
    } else if (ch.topic === "/metrics") {
      metrics = d;
    }
  }
  if (BigInt(total) !== stats.messageCount) fail(file, `read ${total} messages, statistics say ${stats.messageCount}`);
  for (const [id, n] of stats.channelMessageCounts) {
    const topic = reader.channelsById.get(id).topic;
    if (BigInt(channels[topic].count) !== BigInt(n)) fail(file, `${topic}: read ${channels[topic].count}, statistics say ${n}`);
  }

  // The stream reader: every record in file order, without the summary.
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(bytes);
  let streamed = 0;
  for (let rec; (rec = stream.nextRecord()); ) if (rec.type === "Message") streamed++;
  if (!stream.done()) fail(file, "the stream reader did not reach the closing magic");

  const metadata = {};
  for await (const m of reader.readMetadata()) metadata[m.name] = Object.fromEntries(m.metadata);
  const attachments = {};
  for await (const a of reader.readAttachments({ validateCrcs: true })) attachments[a.name] = decoder.decode(a.data);

  for (const fx of Object.values(foxglove)) delete fx.published;
  return {
    file, foxglove, profile: reader.header.profile, library: reader.header.library,
    statistics: { messageCount: Number(stats.messageCount), chunkCount: stats.chunkCount,
                  channelCount: stats.channelCount, schemaCount: stats.schemaCount,
                  attachmentCount: stats.attachmentCount, metadataCount: stats.metadataCount,
                  messageStartTime: stats.messageStartTime.toString(),
                  messageEndTime: stats.messageEndTime.toString() },
    chunkCount: reader.chunkIndexes.length, channels, streamedMessages: streamed, columns, logTimes,
    nonfinite, events, metrics, metadata, attachments,
  };
}

(async () => {
  for (const file of process.argv.slice(2)) console.log(JSON.stringify(await check(file)));
})().catch((e) => {
  console.error(e && e.stack ? e.stack : String(e));
  process.exit(1);
});
