"""Writing ``log.mcap``: the messages of a run's samples, events and metrics, compressed in
chunks, with the resolved scenario attached (see :mod:`eatrun.io.mcap`).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import struct
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import IO, Any

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from eatrun import __version__
from eatrun.analysis.metrics import clipped_mask
from eatrun.io.mcap.foxglove import foxglove_channels, foxglove_messages
from eatrun.io.mcap.schemas import (
    _EVENT_SCHEMA,
    _MAGIC,
    _METRICS_SCHEMA,
    _NONFINITE_TEXT,
    CHUNK_SIZE,
    FORMAT_VERSION,
    LIBRARY,
    METADATA_NAME,
    RESOLVED_ATTACHMENT,
    INPUT_MEDIA_TYPE,
    SOURCE_ATTACHMENT,
    YAML_MEDIA_TYPE,
    McapLogError,
    _extras,
    _plant,
    _Run,
    _sample_schema,
    _Topic,
    _topics,
)
from eatrun.io.output import atomic_write, command_line, float_texts, read_csv

# --------------------------------------------------------------------------------------------
# JSON text


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def _finite(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (JSON has no NaN / inf)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


def _sample_messages(topics: list[_Topic]) -> list[bytes]:
    """The JSON text of every per-sample message, in file order.

    Sample 0's message of each topic (in ``topics`` order), then sample 1's, and so on. All the
    values go through one :func:`eatrun.io.output.float_texts` call (the CSV's formatter, so a
    value has the same text in both files) and one ``%`` fill of a per-sample template; a
    message with a non-finite value gets ``null`` there and a ``nonfinite`` member naming it.
    """
    if not topics:
        return []
    names = [name for tp in topics for name in tp.fields]
    table = np.column_stack([np.asarray(values, dtype=np.float64) for tp in topics
                             for values, _ in tp.fields.values()])
    n = table.shape[0]
    if n == 0:
        return []
    values = float_texts(table.reshape(-1))[1:-1].split(b",")
    tmpl = b"\n".join(
        b"{" + b",".join(json.dumps(name).replace("%", "%%").encode() + b":%b" for name in tp.fields) + b"}"
        for tp in topics) + b"\n"
    msgs = ((tmpl * n) % tuple(values)).split(b"\n")
    del msgs[-1]
    bad = ~np.isfinite(table)
    if bad.any():
        topic_of = np.repeat(np.arange(len(topics)), [len(tp.fields) for tp in topics])
        per_msg: dict[int, dict[str, str]] = {}
        for k, j in np.argwhere(bad).tolist():
            per_msg.setdefault(k * len(topics) + int(topic_of[j]), {})[names[j]] = \
                _NONFINITE_TEXT[repr(float(table[k, j]))]
        for i, nf in per_msg.items():
            msgs[i] = msgs[i][:-1] + b',"nonfinite":' + _dumps(nf) + b"}"
    return msgs


def _ns(t: float) -> int:
    ns = round(float(t) * 1e9)
    if ns < 0:
        raise McapLogError(f"time {t!r} s is negative: MCAP log times start at 0")
    return ns


# --------------------------------------------------------------------------------------------
# The log: schemas, channels, metadata, attachments, messages in file order


@dataclass
class _Log:
    schemas: list[tuple[str, bytes]] = field(default_factory=list)
    """(name, JSON Schema) of schema ids 1, 2, ..."""
    channels: list[tuple[str, int]] = field(default_factory=list)
    """(topic, schema id) of channel ids 1, 2, ..."""
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    attachments: list[tuple[str, str, bytes]] = field(default_factory=list)
    """(name, media type, data)."""
    channel_ids: list[int] = field(default_factory=list)
    log_times: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)

    def add_channel(self, topic: str, schema_name: str, schema: dict[str, Any] | bytes) -> int:
        """Register ``topic`` with its schema (a dict, or its JSON text); channels whose schema
        has the same name and text share one schema record."""
        data = schema if isinstance(schema, bytes) else json.dumps(schema, indent=None).encode()
        if (schema_name, data) in self.schemas:
            sid = self.schemas.index((schema_name, data)) + 1
        else:
            self.schemas.append((schema_name, data))
            sid = len(self.schemas)
        self.channels.append((topic, sid))
        return len(self.channels)


def _events(t: np.ndarray, clipped: dict[str, np.ndarray]) -> list[tuple[int, str, str]]:
    """(sample, event, signal) of every saturation on/off transition, in time order."""
    out = []
    for name, mask in clipped.items():
        m = np.asarray(mask, bool)
        if not len(m):
            continue
        prev = np.concatenate(([False], m[:-1]))
        for k in np.flatnonzero(m != prev).tolist():
            out.append((k, "saturation_on" if m[k] else "saturation_off", name))
    out.sort(key=lambda e: e[0])
    return out


def _build_log(run: _Run) -> _Log:
    log = _Log()
    topics = _topics(run)
    cols = run.cols
    t = cols["t"]
    n = len(t)
    ids = [log.add_channel(tp.topic, tp.schema_name, _sample_schema(tp)) for tp in topics]
    ev_id = log.add_channel("/events", "eatrun.Event", _EVENT_SCHEMA)
    m_id = log.add_channel("/metrics", "eatrun.Metrics", _METRICS_SCHEMA)
    fox_ids = {topic: log.add_channel(topic, name, data) for topic, name, data in foxglove_channels(run.scenario)}
    meta = dict(run.meta)
    meta["columns"] = json.dumps(list(cols))
    meta["column_topics"] = json.dumps({c: next(tp.topic for tp in topics if c in tp.fields) for c in cols})
    meta["samples"] = str(n)
    log.metadata.append((METADATA_NAME, meta))
    log.attachments.append((RESOLVED_ATTACHMENT, YAML_MEDIA_TYPE, run.resolved_yaml.encode()))
    if run.source_text is not None:
        log.attachments.append((SOURCE_ATTACHMENT, YAML_MEDIA_TYPE, run.source_text.encode()))
    for f in run.inputs:  # every file the scenario read, so that --rerun needs none of them
        log.attachments.append((f.copy_name, INPUT_MEDIA_TYPE, f.data))
    if run.inputs:
        meta["inputs"] = json.dumps([f.record() for f in run.inputs])

    msgs = _sample_messages(topics)
    times = np.rint(np.asarray(t, float) * 1e9)  # = round(t * 1e9): both round half to even
    if n and times[0] < 0:
        raise McapLogError(f"time {t[0]!r} s is negative: MCAP log times start at 0")
    lt = times.astype(np.int64)
    per = len(topics)
    chan = np.tile(np.asarray(ids, np.int64), n)
    stamps = np.repeat(lt, per)
    tl = t.tolist()
    inserts: list[tuple[int, int, bytes]] = []  # (sample, channel id, JSON), after that sample's messages
    for k, event, signal in _events(t, run.clipped):
        what = "starts being clipped" if event == "saturation_on" else "stops being clipped"
        inserts.append((k, ev_id, _dumps({"t": tl[k], "event": event, "signal": signal, "status": None,
                                          "message": f"{signal} {what}"})))
    inserts += [(k, fox_ids[topic], text) for k, topic, text in foxglove_messages(run.scenario, _plant(run.scenario),
                                                                                  cols, lt)]
    inserts.sort(key=lambda e: e[0])  # stable: a sample's events before its Foxglove messages
    if inserts:
        at = [(k + 1) * per for k, _, _ in inserts]
        merged: list[bytes] = []
        prev = 0
        for pos, (_, _, text) in zip(at, inserts):
            merged += msgs[prev:pos]
            merged.append(text)
            prev = pos
        merged += msgs[prev:]
        msgs = merged
        chan = np.insert(chan, at, [c for _, c, _ in inserts])
        stamps = np.insert(stamps, at, lt[[k for k, _, _ in inserts]])
    log.data = msgs
    log.channel_ids = chan.tolist()
    log.log_times = stamps.tolist()
    last = int(times[-1]) if n else 0
    t_end = float(tl[-1]) if n else 0.0
    if run.status != "completed":
        te = float(run.t_event) if run.t_event is not None else t_end
        t_end = max(te, t_end)
        log.data.append(_dumps({"t": te, "event": "divergence", "signal": None, "status": run.status,
                                "message": run.message}))
        log.channel_ids.append(ev_id)
        log.log_times.append(max(_ns(te), last))
    end_ns = max(_ns(t_end), last)
    log.data.append(_dumps({"t": t_end, "event": "end", "signal": None, "status": run.status,
                            "message": run.message}))
    log.data.append(_dumps(_finite(run.metrics)))
    log.channel_ids += [ev_id, m_id]
    log.log_times += [end_ns, end_ns]
    return log


# --------------------------------------------------------------------------------------------
# The MCAP container (byte-identical to mcap.writer.Writer with its defaults)

_MESSAGE_HEADER = np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                            ("log_time", "<u8"), ("publish_time", "<u8")])
_MESSAGE_INDEX_HEADER = struct.Struct("<BQHI")


def _compress(data: bytes) -> bytes:
    """zstd level 1: on this JSON it is both faster and smaller than the default level 3."""
    return zstandard.ZstdCompressor(level=1).compress(data)


_PARALLEL_BYTES = 2 * CHUNK_SIZE
"""Below this much chunk data, compressing in threads costs more than it saves."""


def _compress_all(payloads: list[bytes]) -> list[tuple[bytes, int]]:
    """(zstd frame, CRC-32) of each chunk's data, in order.

    Each frame is exactly what :func:`_compress` makes of its chunk alone; with two or more
    cores and a few MiB of data the chunks are shared out to threads in contiguous runs (zstd
    and zlib release the GIL while they work).
    """
    def work(group: list[bytes]) -> list[tuple[bytes, int]]:
        return [(_compress(p), zlib.crc32(p)) for p in group]

    workers = min(os.cpu_count() or 1, len(payloads), 4)
    if workers < 2 or sum(map(len, payloads)) < _PARALLEL_BYTES:
        return work(payloads)
    cuts = np.linspace(0, len(payloads), workers + 1).round().astype(int).tolist()
    with ThreadPoolExecutor(workers) as pool:
        parts = list(pool.map(work, [payloads[a:b] for a, b in itertools.pairwise(cuts)]))
    return list(itertools.chain.from_iterable(parts))


def _write_container(f: IO[bytes], log: _Log, profile: str = "", library: str = LIBRARY,
                     chunk_size: int = CHUNK_SIZE) -> None:
    pos = 0

    def out(data: bytes) -> None:
        nonlocal pos
        f.write(data)
        pos += len(data)

    def record(r: Any) -> bytes:
        rb = RecordBuilder()
        r.write(rb)
        return rb.end()

    out(_MAGIC + record(Header(profile, library)))
    schemas = [Schema(id=i, data=d, encoding="jsonschema", name=name) for i, (name, d) in enumerate(log.schemas, 1)]
    channels = [Channel(id=i, topic=topic, message_encoding="json", schema_id=sid, metadata={})
                for i, (topic, sid) in enumerate(log.channels, 1)]
    prelude = b"".join(record(r) for r in (*schemas, *channels))  # they open the first chunk
    metadata_indexes, attachment_indexes = [], []
    for name, data in log.metadata:
        rec = record(Metadata(name=name, metadata=data))
        metadata_indexes.append(MetadataIndex(offset=pos, length=len(rec), name=name))
        out(rec)
    for name, media_type, data in log.attachments:
        rec = record(Attachment(create_time=0, log_time=0, name=name, media_type=media_type, data=data))
        attachment_indexes.append(AttachmentIndex(offset=pos, length=len(rec), log_time=0, create_time=0,
                                                  data_size=len(data), name=name, media_type=media_type))
        out(rec)

    m = len(log.data)
    lengths = np.fromiter(map(len, log.data), dtype=np.int64, count=m)
    head = np.empty(m, _MESSAGE_HEADER)
    head["op"] = Opcode.MESSAGE
    head["length"] = lengths + 22
    head["channel"] = log.channel_ids
    head["sequence"] = 0
    head["log_time"] = log.log_times
    head["publish_time"] = head["log_time"]
    hb = head.tobytes()
    size = _MESSAGE_HEADER.itemsize
    ends = np.cumsum(lengths + size)  # end of message i, counted from the first message
    lts = head["log_time"]
    chans = head["channel"]
    heads = np.frombuffer(hb, dtype=f"V{size}").tolist() if m else []  # one bytes object per header
    spans = []  # (start, stop, offsets of the messages in the chunk's data) of each chunk
    start, base = 0, len(prelude)
    while start < m:
        before = int(ends[start - 1]) if start else 0
        # mcap's Writer closes a chunk after the message that takes it past chunk_size
        last = max(int(np.searchsorted(ends, chunk_size - base + before, side="right")), start)
        stop = min(last + 1, m)
        spans.append((start, stop, base + np.concatenate(([0], ends[start:stop - 1] - before))))
        start, base = stop, 0
    payloads = [(prelude if i == 0 else b"") + b"".join(
        itertools.chain.from_iterable(zip(heads[a:b], log.data[a:b]))) for i, (a, b, _) in enumerate(spans)]
    del heads
    chunk_indexes = []
    for (start, stop, offsets), chunk_data, (compressed, crc) in zip(spans, payloads, _compress_all(payloads)):
        t_lo, t_hi = int(lts[start:stop].min()), int(lts[start:stop].max())
        rec = record(Chunk(compression="zstd", data=compressed, message_start_time=t_lo, message_end_time=t_hi,
                           uncompressed_crc=crc, uncompressed_size=len(chunk_data)))
        chunk_start = pos
        out(rec)
        index_start = pos
        ch = chans[start:stop]
        uniq, first = np.unique(ch, return_index=True)
        index_offsets, index_parts, mi_len = {}, [], 0
        for c in uniq[np.argsort(first)].tolist():
            sel = ch == c
            entries = np.empty((int(np.count_nonzero(sel)), 2), "<u8")
            entries[:, 0] = lts[start:stop][sel]
            entries[:, 1] = offsets[sel]
            body = entries.tobytes()
            index_offsets[c] = index_start + mi_len
            index_parts.append(_MESSAGE_INDEX_HEADER.pack(Opcode.MESSAGE_INDEX, 6 + len(body), c, len(body)) + body)
            mi_len += len(index_parts[-1])
        out(b"".join(index_parts))
        chunk_indexes.append(ChunkIndex(
            message_start_time=t_lo, message_end_time=t_hi, chunk_start_offset=chunk_start, chunk_length=len(rec),
            message_index_offsets=index_offsets, message_index_length=mi_len, compression="zstd",
            compressed_size=len(compressed), uncompressed_size=len(chunk_data)))

    out(record(DataEnd(0)))
    counts: dict[int, int] = {}
    if m:
        uniq, first, cnt = np.unique(chans, return_index=True, return_counts=True)
        for j in np.argsort(first).tolist():
            counts[int(uniq[j])] = int(cnt[j])
    stats = Statistics(
        attachment_count=len(attachment_indexes), channel_count=len(channels), channel_message_counts=counts,
        chunk_count=len(chunk_indexes), message_count=m, metadata_count=len(metadata_indexes),
        message_start_time=int(lts.min()) if m else 0, message_end_time=int(lts.max()) if m else 0,
        schema_count=len(schemas))
    summary_start = pos
    summary = b""
    offsets_list = []
    for opcode, group in ((Opcode.SCHEMA, schemas), (Opcode.CHANNEL, channels), (Opcode.STATISTICS, [stats]),
                          (Opcode.CHUNK_INDEX, chunk_indexes), (Opcode.ATTACHMENT_INDEX, attachment_indexes),
                          (Opcode.METADATA_INDEX, metadata_indexes)):
        data = b"".join(record(r) for r in group)
        offsets_list.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                          group_length=len(data)))
        summary += data
    summary_offset_start = summary_start + len(summary)
    summary += b"".join(record(o) for o in offsets_list)
    crc = zlib.crc32(summary)
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc)
    out(summary)
    out(record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)))
    out(_MAGIC)


# --------------------------------------------------------------------------------------------
# Public API


def _meta(loaded: Any, command: list[str], status: str, origin: str) -> dict[str, str]:
    s = loaded.scenario
    return {
        "format_version": FORMAT_VERSION,
        "eatrun_version": __version__,
        "scenario": s.name,
        "method": s.tracking.method,
        "plant": s.plant.type,
        "controller": s.controller.type,
        "path": s.path.type,
        "status": status,
        "output_dt": repr(float(s.simulation.output_dt)),
        "command": json.dumps(command),
        "scenario_file": str(loaded.source),
        "overrides": json.dumps(list(loaded.overrides)),
        "origin": origin,
    }


def _write(path: Path, run: _Run) -> None:
    log = _build_log(run)
    atomic_write(Path(path), lambda f: _write_container(f, log), mode="wb")


def write_mcap(path: Path, loaded: Any, res: Any, cols: dict[str, np.ndarray], metrics: dict[str, Any],
               command: list[str] | None = None, provenance: dict[str, Any] | None = None) -> None:
    """Write the MCAP log of a run to ``path`` (atomically: a temporary sibling, then rename).

    Parameters
    ----------
    path
        The file to write.
    loaded
        The :class:`eatrun.scenario.sections.LoadedScenario` that was run (provenance, attachments).
    res
        Its :class:`eatrun.engine.simulate.SimulationResult` (reference derivatives, events).
    cols
        The ``timeseries.csv`` columns (:func:`eatrun.io.timeseries.columns`).
    metrics
        The metrics dict of ``metrics.json``.
    command
        The command line recorded in the metadata (default: this process's).
    provenance
        More metadata entries, each JSON-encoded (``{"rerun_of": {...}}`` also sets
        ``origin`` to ``rerun``).
    """
    _write(path, _run_from_result(loaded, res, cols, metrics, command, provenance))


def _run_from_result(loaded: Any, res: Any, cols: dict[str, np.ndarray], metrics: dict[str, Any],
                     command: list[str] | None = None, provenance: dict[str, Any] | None = None) -> _Run:
    s = loaded.scenario
    origin = "rerun" if provenance and "rerun_of" in provenance else "simulate"
    meta = _meta(loaded, command or command_line(), res.status, origin)
    for key, value in (provenance or {}).items():
        meta[key] = json.dumps(value)
    return _Run(
        scenario=s, resolved_yaml=loaded.resolved_yaml(), source_text=loaded.text,
        meta=meta, cols=cols,
        extra=_extras(s, res.loop.plant, cols, res.signals.ref), clipped=clipped_mask(res), status=res.status,
        message=res.message, t_event=res.t_event, metrics=metrics,
        inputs=[f for _, f in sorted(getattr(loaded, "inputs", {}).items())])


def write_mcap_from_folder(run_dir: Path, out: Path | None = None) -> Path:
    """Rebuild ``log.mcap`` of a run folder from timeseries.csv, metrics.json and
    scenario.resolved.yaml (nothing is simulated); returns the path written.

    The reference derivatives and the flat-output error are evaluated at the logged samples
    with the same array code as in the run; saturation events come from the logged demanded
    and applied signals; divergence and end from metrics.json. ``out`` defaults to
    ``run_dir/log.mcap`` (replaced if it exists).
    """
    from eatrun.model.perturbations import build_custom, build_wrappers
    from eatrun.scenario.load import load_scenario_text
    from eatrun.util.xp import ARRAY

    run_dir = Path(run_dir)
    paths = {n: run_dir / n for n in ("timeseries.csv", "metrics.json", "scenario.resolved.yaml")}
    for p in paths.values():
        if not p.is_file():
            raise McapLogError(f"{run_dir}: no {p.name}; cannot build log.mcap without it")
    from eatrun.scenario.yamlio import read_scenario_text

    resolved = read_scenario_text(paths["scenario.resolved.yaml"])  # ScenarioError if not UTF-8 text
    manifest: dict[str, Any] = {}
    if (run_dir / "manifest.json").is_file():
        try:
            manifest = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            manifest = {}
        if not isinstance(manifest, dict):
            manifest = {}
    from eatrun.util.inputs import folder_copies, scenario_sha256

    try:  # the files the run read, from their copies in the folder (not from where they were)
        copies = folder_copies(run_dir, manifest.get("inputs"))
    except ValueError as exc:
        raise McapLogError(str(exc)) from None
    loaded = load_scenario_text(resolved, file=str(paths["scenario.resolved.yaml"]), provided=copies)
    try:
        cols = read_csv(paths["timeseries.csv"])
        metrics = json.loads(paths["metrics.json"].read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise McapLogError(f"{run_dir}: cannot read the run folder: {exc}") from None
    if not isinstance(metrics, dict):
        raise McapLogError(f"{paths['metrics.json']}: holds {type(metrics).__name__}, not a mapping")
    source_text = None
    src = manifest.get("scenario_file")
    if isinstance(src, str) and Path(src).is_file():  # the original file, if it is still the same
        try:
            text = Path(src).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            text = None
        recorded = {r["key"]: r["sha256"] for r in manifest.get("inputs") or [] if isinstance(r, dict)
                    and "key" in r and "sha256" in r}
        if text is not None and scenario_sha256(text, recorded) == manifest.get("scenario_sha256"):
            source_text = text
    s = loaded.scenario
    plant = _plant(s)
    missing = [c for c in ("t", "r", *plant.state_names, *plant.input_names) if c not in cols]
    if missing:
        raise McapLogError(f"{paths['timeseries.csv']}: missing column(s) {', '.join(missing)}")
    sat = s.perturbations.saturation
    pre, clip = build_wrappers(plant, s.perturbations.delta, dict(sat.limits), sat.enabled, sat.anti_windup)
    q = tuple(cols[n] for n in plant.state_names)
    a = plant.actuators(q, tuple(cols[n] for n in plant.input_names))
    for w in pre:
        a = w.apply(a, q, ARRAY)
    for c in build_custom(s, plant).get("custom_actuator", ()):  # registered actuator perturbations, as in the run
        a = c.apply(a, q, cols["t"])
    applied = tuple(cols.get(f"{n}_applied", a[i]) for i, n in enumerate(plant.actuator_names))
    clipped = clipped_mask(SimpleNamespace(loop=SimpleNamespace(sat=tuple(clip), plant=plant), t=cols["t"],
                                           signals=SimpleNamespace(a_pre=a, a=applied)))
    loaded.source = manifest.get("scenario_file", loaded.source)
    loaded.overrides = list(manifest.get("overrides", []))
    status = str(metrics.get("status", "completed"))
    meta = _meta(loaded, list(manifest.get("command", [])), status, "export")
    for key in ("rerun_of", "plugins"):  # the run's own record, not this process's
        if key in manifest:
            meta[key] = json.dumps(manifest[key])
    run = _Run(
        scenario=s, resolved_yaml=resolved, source_text=source_text, meta=meta, cols=cols,
        extra=_extras(s, plant, cols), clipped=clipped, status=status, message=str(metrics.get("message", "")),
        t_event=metrics.get("t_event"), metrics=metrics, inputs=[f for _, f in sorted(loaded.inputs.items())])
    target = Path(out) if out is not None else run_dir / "log.mcap"
    _write(target, run)
    return target
