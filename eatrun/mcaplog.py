"""The run's MCAP log (``log.mcap``): every sample of ``timeseries.csv`` as JSON messages.

Layout (profile "", library ``eatrun <version>``, message encoding ``json``, schema encoding
``jsonschema``; log_time = publish_time = simulated time in integer ns, ``round(t * 1e9)``):

- per sample, in this order: ``/state`` (the plant state), ``/reference`` (r, the reference
  position at r and its first r-derivative ``x_des_dot``, ...), ``/input`` (demanded inputs
  and ``*_applied``), ``/error`` (position error ``e_x``, ...; PVTOL: the whole flat-output
  error e_z = z - z_des, ``e_x``, ``e_x_dot``, ``e_x_ddot``, ``e_x_dddot``, same for y),
  ``/tracking`` (r, sigma, V, r_minus_t); every message carries its sample's ``t``;
- ``/events``: saturation on/off per clipped signal (at the sample where it starts / stops),
  divergence (status not ``completed``, at ``t_event``), end of run;
- ``/metrics``: one message at the end, the metrics dict of ``metrics.json``.

A value that is not finite is written as ``null`` and named in the message's ``nonfinite``
member (``{"u1": "Infinity"}``), so :func:`read_mcap_columns` rebuilds the CSV exactly. A
metadata record ``eatrun`` holds the provenance and the CSV column order; the resolved scenario
and the scenario as written are attachments ``scenario.resolved.yaml`` and
``scenario.source.yaml``, and every file the scenario read (:mod:`eatrun.inputs`) an attachment
``inputs/<key>/<file name>`` of its bytes, listed (key, path, SHA-256) in the metadata's
``inputs``, so that ``--rerun`` needs none of them.

Speed: a 7.5 s run at 1 ms is ~37,500 per-sample messages. Going through
``mcap.writer.Writer.add_message`` costs ~10 us a message (~0.4 s), so the file is assembled
here from the same record classes (:mod:`mcap.records`) with the message records and message
indexes packed in bulk. The output is byte-for-byte what ``mcap.writer.Writer`` (defaults:
chunked, 1 MiB chunks, zstd, all indexes, statistics, summary offsets, CRCs) writes for the
same calls, except that chunks are compressed at zstd level 1 (the Writer uses level 3, which
here is slower and larger); ``tests/test_mcaplog.py`` checks that. The chunks are compressed
in threads when there are several. The JSON text of the per-sample messages is made by one
``orjson`` serialisation of all their values (shortest round-trip text, the same formatter
as ``timeseries.csv``: :func:`eatrun.output.float_texts`) and one fill of a per-sample
template, not by formatting value by value (Python's ``repr`` costs ~1 us a float here).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import struct
import zlib
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import IO, Any

import numpy as np
import orjson
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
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

from . import __version__
from .errors import EatrunError
from .metrics import clipped_mask
from .output import atomic_write, command_line, float_texts, read_csv

LIBRARY = f"eatrun {__version__}"
METADATA_NAME = "eatrun"
RESOLVED_ATTACHMENT = "scenario.resolved.yaml"
SOURCE_ATTACHMENT = "scenario.source.yaml"
YAML_MEDIA_TYPE = "application/yaml"
INPUT_MEDIA_TYPE = "application/octet-stream"
"""Media type of the attachments of input files (their bytes as read; a waypoint CSV is text/csv
in spirit, but any file a scenario reads is stored as it was)."""
SAMPLE_TOPICS = ("/state", "/reference", "/input", "/error", "/tracking")
CHUNK_SIZE = 1024 * 1024
"""mcap.writer.Writer's default chunk size (uncompressed bytes)."""
FORMAT_VERSION = "1"
MAX_REFERENCE_ORDER = 1
"""Highest r-derivative of the reference on /reference (the first: the reference velocity)."""
_JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
_MAGIC = b"\x89MCAP0\r\n"
_NONFINITE_TEXT = {"nan": "NaN", "inf": "Infinity", "-inf": "-Infinity"}
_NONFINITE_VALUE = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


class McapLogError(EatrunError):
    """An MCAP log cannot be read or written (not an MCAP file, not an eatrun log, ...)."""


# --------------------------------------------------------------------------------------------
# Channel definitions (shared by write_mcap and write_mcap_from_folder)

_GENERIC = {
    "t": "simulated time, s",
    "r": "path parameter r (time along the reference), s",
    "sigma": "tracking rate sigma = dr/dt, dimensionless",
    "V": "the controller's Lyapunov function V(e) (PVTOL: e_z^T P e_z over the flat-output error, "
         "in the mixed units of e_z squared; integrator: e^2/2, m^2; unicycle: (z1^2 + z2^2 + z3^2/k2)/2, m^2)",
    "r_minus_t": "r - t, s (negative: the reference is behind time)",
}
_PLANT_UNITS: dict[str, dict[str, tuple[str, str]]] = {
    "pvtol": {
        "x": ("horizontal position", "m"), "x_dot": ("horizontal velocity", "m/s"),
        "y": ("vertical position", "m"), "y_dot": ("vertical velocity", "m/s"),
        "theta": ("roll angle", "rad"), "theta_dot": ("roll rate", "rad/s"),
        "T": ("thrust", "N"), "T_d": ("thrust command (the thrust integrator's state)", "N"),
        "u1": ("rate of the thrust command, dT_d/dt", "N/s"), "u2": ("stabilator input", "rad"),
    },
    "integrator": {"x": ("position", "m"), "u": ("velocity input", "m/s")},
    "unicycle": {
        "x": ("position x", "m"), "y": ("position y", "m"), "theta": ("heading", "rad"),
        "u1": ("forward speed", "m/s"), "u2": ("turn rate", "rad/s"),
    },
}
_DERIV = ("", "_dot", "_ddot", "_dddot")


def _suffix(k: int) -> str:
    return _DERIV[k] if k < len(_DERIV) else f"_d{k}"


def _per_s(k: int) -> str:
    return "m" if k == 0 else ("m/s" if k == 1 else f"m/s^{k}")


@dataclass
class _Topic:
    topic: str
    schema_name: str
    description: str
    fields: dict[str, tuple[np.ndarray, str]] = field(default_factory=dict)
    """field -> (values over the samples, description with units); ``t`` first."""


@dataclass
class _Run:
    """Everything a log is made of, from a SimulationResult or from a run folder."""

    scenario: Any
    resolved_yaml: str
    source_text: str | None
    meta: dict[str, str]
    cols: dict[str, np.ndarray]
    extra: dict[str, dict[str, np.ndarray]]
    """topic -> field -> values not in the CSV (reference derivatives, flat-output error)."""
    clipped: dict[str, np.ndarray]
    status: str
    message: str
    t_event: float | None
    metrics: dict[str, Any]
    inputs: list[Any] = field(default_factory=list)
    """The :class:`eatrun.inputs.InputFile` s the scenario read (attachments ``inputs/<key>/<name>``)."""


def _plant(s: Any) -> Any:
    from .models import PLANTS

    return PLANTS.get(s.plant.type).plant(s.plant)


def _describe(name: str, plant_type: str, plant: Any) -> str:
    units = _PLANT_UNITS.get(plant_type, {})
    if name in _GENERIC:
        return _GENERIC[name]
    if name in units:
        what, unit = units[name]
        return f"{what}, {unit}"
    if name.endswith("_applied"):
        base = name[: -len("_applied")]
        unit = units.get(base, ("", "units of the signal"))[1]
        return f"actuator signal {base} as applied to the plant, after the perturbations (delta, saturation), {unit}"
    for p in plant.position_names:
        for k in range(8):
            if name == f"{p}_des{_suffix(k)}":
                return (f"reference {p} position at r, m" if k == 0 else
                        f"derivative {k} of the reference {p} position with respect to r, {_per_s(k)}")
            if name == f"e_{p}{_suffix(k)}":
                return (f"position error {p} - {p}_des(r), m" if k == 0 else
                        f"flat-output error e_z component: derivative {k} of {p} (controller's model) minus "
                        f"derivative {k} of {p}_des at r, {_per_s(k)}")
    return f"column {name} (units not recorded)"


def _extras(s: Any, plant: Any, cols: dict[str, np.ndarray], ref: Any = None) -> dict[str, dict[str, np.ndarray]]:
    """Reference r-derivatives and (PVTOL) the flat-output error, from the CSV columns.

    ``ref`` is the path's flat output at the samples (``res.signals.ref``); without it it is
    evaluated from the path at the logged r (the same array computation as in the run).
    """
    from .xp import ARRAY

    n = cols["t"].shape
    if ref is None:
        from .paths import PATHS

        ref = PATHS.get(s.path.type)(s.path).flat(cols["r"], plant.path_order, ARRAY)
    reference: dict[str, np.ndarray] = {}
    for axis, p in zip(ref, plant.position_names):
        for k in range(1, min(len(axis), MAX_REFERENCE_ORDER + 1)):
            reference[f"{p}_des{_suffix(k)}"] = np.array(np.broadcast_to(np.asarray(axis[k], float), n))
    error: dict[str, np.ndarray] = {}
    if s.plant.type == "pvtol":
        from .models.pvtol import state_to_flat

        z = state_to_flat(tuple(cols[name] for name in plant.state_names), s.plant, ARRAY)
        for zp, axis, p in zip(z, ref, plant.position_names):
            for k in range(1, len(zp)):
                error[f"e_{p}{_suffix(k)}"] = np.array(np.broadcast_to(np.asarray(zp[k] - axis[k], float), n))
    return {"/reference": reference, "/error": error}


def _topics(run: _Run) -> list[_Topic]:
    """The per-sample channels: every CSV column goes to one of them (``t`` to all)."""
    s = run.scenario
    plant = _plant(s)
    cols = run.cols
    pos = plant.position_names
    spec = [
        ("/state", "eatrun.State", "plant state q at the sample", list(plant.state_names)),
        ("/reference", "eatrun.Reference", "path parameter and reference position at r (and its r-derivatives)",
         ["r", *[f"{p}_des" for p in pos]]),
        ("/input", "eatrun.Input", "demanded inputs u (before perturbations) and applied actuator signals",
         [*plant.input_names, *[c for c in cols if c.endswith("_applied")]]),
        ("/error", "eatrun.Error", "position error p - p_des(r) and, for the PVTOL, the flat-output error "
                                   "e_z = z - z_des(r) the controller acts on", [f"e_{p}" for p in pos]),
        ("/tracking", "eatrun.Tracking", "tracking-rate regulation signals", ["r", "sigma", "V"]),
    ]
    extra = {k: dict(v) for k, v in run.extra.items()}
    extra.setdefault("/tracking", {})["r_minus_t"] = cols["r"] - cols["t"]
    used = {"t"}
    topics = []
    for topic, schema, desc, names in spec:
        tp = _Topic(topic, schema, desc)
        for name in ["t", *names]:
            if name in cols:
                tp.fields[name] = (cols[name], _describe(name, s.plant.type, plant))
                used.add(name)
        for name, values in extra.get(topic, {}).items():
            tp.fields[name] = (values, _describe(name, s.plant.type, plant))
        topics.append(tp)
    rest = [c for c in cols if c not in used]
    if rest:  # a column added to timeseries.csv later than this module: keep it
        topics.append(_Topic("/other", "eatrun.Other", "other columns of timeseries.csv",
                             {"t": (cols["t"], _GENERIC["t"]),
                              **{c: (cols[c], _describe(c, s.plant.type, plant)) for c in rest}}))
    return topics


def _sample_schema(tp: _Topic) -> dict[str, Any]:
    props: dict[str, Any] = {name: {"type": ["number", "null"], "description": desc + (
        "; null where not finite (see nonfinite)" if name != "t" else "")}
        for name, (_, desc) in tp.fields.items()}
    props["t"]["type"] = "number"
    props["nonfinite"] = {"type": "object", "description": "fields written as null because their value is not "
                          "finite, with that value", "additionalProperties": {"enum": list(_NONFINITE_VALUE)}}
    return {"$schema": _JSON_SCHEMA, "title": tp.schema_name, "description": tp.description, "type": "object",
            "properties": props, "required": list(tp.fields), "additionalProperties": False}


_NUM = ["number", "null"]
_METRICS_FIELDS: dict[str, tuple[Any, str]] = {
    "status": ("string", "completed, diverged or solver_failed"),
    "message": ("string", "how the run ended, in plain words"),
    "t_end": (_NUM, "time of the last sample, s"),
    "t_event": (_NUM, "time the run failed, s (null when completed)"),
    "iae": (_NUM, "integral of the position-error norm, m s"),
    "ise": (_NUM, "integral of the squared position-error norm, m^2 s"),
    "max_error": (_NUM, "largest position-error norm, m"),
    "final_error": (_NUM, "last position-error norm, m"),
    "convergence_time": (_NUM, "first time after which the error stays below metrics.tolerance, s"),
    "V_initial": (_NUM, "V at the first sample, V's units"),
    "V_final": (_NUM, "V at the last sample, V's units"),
    "time_to_1pct_V": (_NUM, "first time V < 0.01 V(0), s"),
    "final_r": (_NUM, "r at the last sample, s"),
    "final_r_minus_t": (_NUM, "r - t at the last sample, s"),
    "sigma_min": (_NUM, "smallest sigma, dimensionless"),
    "sigma_max": (_NUM, "largest sigma, dimensionless"),
    "saturation_time": ("number", "time during which any saturated signal is clipped, s"),
    "saturation_time_by_signal": ("object", "clipped time per saturated actuator signal, s"),
    "peak_inputs": ("object", "max |u| of each demanded input, in the input's units"),
    "min_y": (_NUM, "lowest y, m"),
    "max_T_d": (_NUM, "largest thrust command T_d, N"),
    "min_T_d": (_NUM, "smallest thrust command T_d, N"),
    "nfev": ("integer", "right-hand-side evaluations of the solver"),
    "n_steps": ("integer", "solver steps"),
}
_METRICS_SCHEMA = {
    "$schema": _JSON_SCHEMA, "title": "eatrun.Metrics",
    "description": "summary metrics of the run (metrics.json; definitions in eatrun.metrics)", "type": "object",
    "properties": {k: {"type": t, "description": d} for k, (t, d) in _METRICS_FIELDS.items()},
    "additionalProperties": True,
}
_EVENT_SCHEMA = {
    "$schema": _JSON_SCHEMA, "title": "eatrun.Event", "description": "things that happen once in a run",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "time of the event, s"},
        "event": {"enum": ["saturation_on", "saturation_off", "divergence", "end"],
                  "description": "saturation_on/off: a saturated signal starts/stops being clipped at this "
                                 "sample; divergence: the run did not complete; end: end of the run"},
        "signal": {"type": ["string", "null"], "description": "the clipped actuator signal (saturation events)"},
        "status": {"type": ["string", "null"], "description": "the run's status (divergence, end)"},
        "message": {"type": "string", "description": "what happened, in plain words"},
    },
    "required": ["t", "event", "signal", "status", "message"], "additionalProperties": False,
}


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
    values go through one :func:`eatrun.output.float_texts` call (the CSV's formatter, so a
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

    def add_channel(self, topic: str, schema_name: str, schema: dict[str, Any]) -> int:
        self.schemas.append((schema_name, json.dumps(schema, indent=None).encode()))
        self.channels.append((topic, len(self.schemas)))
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
    events = _events(t, run.clipped)
    if events:  # each after the messages of its sample, in _events order
        at = [(k + 1) * per for k, _, _ in events]
        texts = []
        for k, event, signal in events:
            what = "starts being clipped" if event == "saturation_on" else "stops being clipped"
            texts.append(_dumps({"t": tl[k], "event": event, "signal": signal, "status": None,
                                 "message": f"{signal} {what}"}))
        merged: list[bytes] = []
        prev = 0
        for pos, text in zip(at, texts):
            merged += msgs[prev:pos]
            merged.append(text)
            prev = pos
        merged += msgs[prev:]
        msgs = merged
        chan = np.insert(chan, at, ev_id)
        stamps = np.insert(stamps, at, lt[[k for k, _, _ in events]])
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
        The :class:`eatrun.scenario.LoadedScenario` that was run (provenance, attachments).
    res
        Its :class:`eatrun.simulate.SimulationResult` (reference derivatives, events).
    cols
        The ``timeseries.csv`` columns (:func:`eatrun.timeseries.columns`).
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
    from .perturbations import build_wrappers
    from .scenario import load_scenario_text
    from .xp import ARRAY

    run_dir = Path(run_dir)
    paths = {n: run_dir / n for n in ("timeseries.csv", "metrics.json", "scenario.resolved.yaml")}
    for p in paths.values():
        if not p.is_file():
            raise McapLogError(f"{run_dir}: no {p.name}; cannot build log.mcap without it")
    from .yamlio import read_scenario_text

    resolved = read_scenario_text(paths["scenario.resolved.yaml"])  # ScenarioError if not UTF-8 text
    manifest: dict[str, Any] = {}
    if (run_dir / "manifest.json").is_file():
        try:
            manifest = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            manifest = {}
        if not isinstance(manifest, dict):
            manifest = {}
    from .inputs import folder_copies, scenario_sha256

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
    applied = tuple(cols.get(f"{n}_applied", a[i]) for i, n in enumerate(plant.actuator_names))
    clipped = clipped_mask(SimpleNamespace(loop=SimpleNamespace(sat=tuple(clip), plant=plant), t=cols["t"],
                                           signals=SimpleNamespace(a_pre=a, a=applied)))
    loaded.source = manifest.get("scenario_file", loaded.source)
    loaded.overrides = list(manifest.get("overrides", []))
    status = str(metrics.get("status", "completed"))
    meta = _meta(loaded, list(manifest.get("command", [])), status, "export")
    if "rerun_of" in manifest:
        meta["rerun_of"] = json.dumps(manifest["rerun_of"])
    run = _Run(
        scenario=s, resolved_yaml=resolved, source_text=source_text, meta=meta, cols=cols,
        extra=_extras(s, plant, cols), clipped=clipped, status=status, message=str(metrics.get("message", "")),
        t_event=metrics.get("t_event"), metrics=metrics, inputs=[f for _, f in sorted(loaded.inputs.items())])
    target = Path(out) if out is not None else run_dir / "log.mcap"
    _write(target, run)
    return target


class _Reader:
    """An open MCAP file with its errors turned into McapLogError."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def __enter__(self) -> Any:
        try:
            self.f = open(self.path, "rb")
        except OSError as exc:
            raise McapLogError(f"{self.path}: cannot open: {exc.strerror}") from None
        try:
            size = os.fstat(self.f.fileno()).st_size
            if self.f.read(len(_MAGIC)) != _MAGIC:
                raise McapLogError(f"{self.path}: not an MCAP file (it does not start with the MCAP magic bytes)")
            self.f.seek(max(size - len(_MAGIC), 0))
            if size < 2 * len(_MAGIC) or self.f.read(len(_MAGIC)) != _MAGIC:
                raise McapLogError(f"{self.path}: truncated MCAP file (it does not end with the MCAP magic bytes: "
                                   "its writer did not finish)")
            self.f.seek(0)
            return make_reader(self.f)
        except McapLogError:
            self.f.close()
            raise
        except (McapError, ValueError, struct.error, EOFError, OSError) as exc:
            self.f.close()
            raise McapLogError(f"{self.path}: not an MCAP file ({exc})") from None

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.f.close()
        if exc_type is not None and issubclass(exc_type, _DAMAGED):
            raise McapLogError(f"{self.path}: damaged MCAP file ({exc})") from None


_DAMAGED = (McapError, struct.error, EOFError, UnicodeDecodeError, ValueError, OSError, zstandard.ZstdError)
"""What the mcap reader, zstd and the JSON parser raise on a damaged file."""


def _eatrun_metadata(reader: Any, path: Path) -> dict[str, str]:
    for rec in reader.iter_metadata():
        if rec.name == METADATA_NAME:
            return dict(rec.metadata)
    raise McapLogError(f"{path}: not an eatrun log (no '{METADATA_NAME}' metadata record)")


def is_mcap_file(path: Path) -> bool:
    """Whether ``path`` is a file that starts with the MCAP magic bytes (complete or not).

    Parameters
    ----------
    path
        Any path; a missing or unreadable one gives False.
    """
    try:
        with open(path, "rb") as f:
            return f.read(len(_MAGIC)) == _MAGIC
    except OSError:
        return False


def mcap_eatrun_metadata(path: Path) -> dict[str, str]:
    """The ``eatrun`` metadata record of a log (provenance, column order; values are strings).

    Raises
    ------
    McapLogError
        The file cannot be read as MCAP, or has no such record.
    """
    with _Reader(path) as reader:
        return _eatrun_metadata(reader, path)


EXPORT_FORMATS = ("csv", "mcap")


def export_run(run_dir: Path, to: str, force: bool = False) -> Path:
    """Rebuild one log of a run folder from the other (``eatrun export``); returns the file written.

    Parameters
    ----------
    run_dir
        The run folder.
    to
        ``csv``: ``timeseries.csv`` from ``log.mcap`` (the same columns, values and text as the
        CSV the run wrote); ``mcap``: ``log.mcap`` from ``timeseries.csv``, ``metrics.json``,
        ``scenario.resolved.yaml`` and ``manifest.json`` (:func:`write_mcap_from_folder`).
    force
        Replace the target if it exists (otherwise that is an error and nothing is written).

    Raises
    ------
    OutputError
        ``run_dir`` is not a folder, or the target exists without ``force``.
    McapLogError
        The source is missing or cannot be read.
    """
    from .errors import OutputError
    from .output import write_csv

    run_dir = Path(run_dir)
    if to not in EXPORT_FORMATS:
        raise OutputError(f"unknown export format '{to}'; allowed: {', '.join(EXPORT_FORMATS)}")
    if not run_dir.exists():
        raise OutputError(f"{run_dir}: no such run folder")
    if not run_dir.is_dir():
        raise OutputError(f"{run_dir}: not a folder; give the run folder (the one holding log.mcap and timeseries.csv)")
    target = run_dir / ("timeseries.csv" if to == "csv" else "log.mcap")
    if target.exists() and not force:
        raise OutputError(f"{target}: exists; pass --force to replace it")
    if to == "mcap":
        return write_mcap_from_folder(run_dir, target)
    source = run_dir / "log.mcap"
    if not source.is_file():
        raise McapLogError(f"{source}: no such file; cannot build timeseries.csv without it")
    write_csv(target, read_mcap_columns(source))
    return target


def read_mcap_columns(path: Path) -> dict[str, np.ndarray]:
    """The ``timeseries.csv`` columns (same names, order and values) rebuilt from a log."""
    with _Reader(path) as reader:
        meta = _eatrun_metadata(reader, path)
        try:
            names = json.loads(meta["columns"])
            where = json.loads(meta["column_topics"])
        except (KeyError, ValueError):
            raise McapLogError(f"{path}: the '{METADATA_NAME}' metadata has no column list") from None
        by_topic: dict[str, list[str]] = {}
        for c in names:
            by_topic.setdefault(where[c], []).append(c)
        rows: dict[str, list[Any]] = {tp: [] for tp in by_topic}
        patches: list[tuple[str, int, float]] = []
        for _, channel, message in reader.iter_messages(topics=list(by_topic), log_time_order=False):
            tp = channel.topic
            d = orjson.loads(message.data)
            try:
                rows[tp].append(tuple(d[c] for c in by_topic[tp]))
            except KeyError as exc:
                raise McapLogError(f"{path}: a {tp} message has no field {exc}") from None
            for c, v in d.get("nonfinite", {}).items():
                if c in by_topic[tp]:
                    patches.append((c, len(rows[tp]) - 1, _NONFINITE_VALUE[v]))
    counts = {tp: len(r) for tp, r in rows.items()}
    if len(set(counts.values())) > 1:
        raise McapLogError(f"{path}: the per-sample channels have different message counts: {counts}")
    cols: dict[str, np.ndarray] = {}
    arrays = {tp: np.array(r, dtype=float).reshape(len(r), len(by_topic[tp])) for tp, r in rows.items()}
    for tp, cs in by_topic.items():
        for j, c in enumerate(cs):
            cols[c] = np.ascontiguousarray(arrays[tp][:, j])
    for c, i, v in patches:
        cols[c][i] = v
    return {c: cols[c] for c in names}


def inspect_mcap(path: Path) -> dict[str, Any]:
    """What a log holds: channels (topic, schema, message count), time range, metadata, attachments."""
    with _Reader(path) as reader:
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {rec.name: dict(rec.metadata) for rec in reader.iter_metadata()}
        if summary is not None and summary.statistics is not None:
            channels, schemas = summary.channels, summary.schemas
            counts = dict(summary.statistics.channel_message_counts)
            t0, t1 = summary.statistics.message_start_time, summary.statistics.message_end_time
            total = summary.statistics.message_count
            attachments = [{"name": a.name, "media_type": a.media_type, "size": a.data_size}
                           for a in summary.attachment_indexes]
            chunks = summary.statistics.chunk_count
        else:  # no summary: read everything
            channels, schemas, counts = {}, {}, {}
            t0 = t1 = None
            total = 0
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                channels[channel.id] = channel
                if schema is not None:
                    schemas[schema.id] = schema
                counts[channel.id] = counts.get(channel.id, 0) + 1
                t0 = message.log_time if t0 is None else min(t0, message.log_time)
                t1 = message.log_time if t1 is None else max(t1, message.log_time)
                total += 1
            attachments = [{"name": a.name, "media_type": a.media_type, "size": len(a.data)}
                           for a in reader.iter_attachments()]
            chunks = None
    return {
        "path": str(path),
        "profile": header.profile,
        "library": header.library,
        "channels": [{"topic": c.topic, "schema": schemas[c.schema_id].name if c.schema_id in schemas else None,
                      "message_encoding": c.message_encoding, "message_count": counts.get(cid, 0)}
                     for cid, c in sorted(channels.items())],
        "message_count": total,
        "time_range": {"start_ns": t0, "end_ns": t1, "start_s": None if t0 is None else t0 / 1e9,
                       "end_s": None if t1 is None else t1 / 1e9},
        "chunk_count": chunks,
        "metadata": metadata,
        "attachments": attachments,
    }


def format_inspection(info: dict[str, Any]) -> str:
    """The text ``eatrun inspect`` prints for :func:`inspect_mcap`'s result.

    Channels (topic, schema, encoding, message count), the total, the time range (s and ns),
    attachments and every metadata record with its keys and values.
    """
    lines = [f"{info['path']}: MCAP, profile {info['profile']!r}, library {info['library']!r}"]
    chans = info["channels"]
    wt = max([len("topic"), *(len(c["topic"]) for c in chans)])
    ws = max([len("schema"), *(len(str(c["schema"])) for c in chans)])
    lines.append(f"channels ({len(chans)}):")
    lines.append(f"  {'topic':<{wt}}  {'schema':<{ws}}  {'encoding':<8}  messages")
    for c in chans:
        lines.append(f"  {c['topic']:<{wt}}  {c['schema'] or '-':<{ws}}  {c['message_encoding']:<8}  "
                     f"{c['message_count']:>8}")
    chunks = info.get("chunk_count")
    lines.append(f"messages: {info['message_count']}" + (f" in {chunks} chunks" if chunks is not None else ""))
    tr = info["time_range"]
    if tr["start_ns"] is None:
        lines.append("time range: (no messages)")
    else:
        lines.append(f"time range: {tr['start_s']:.9g} s .. {tr['end_s']:.9g} s "
                     f"({tr['start_ns']} .. {tr['end_ns']} ns, log time)")
    lines.append(f"attachments ({len(info['attachments'])}):")
    for a in info["attachments"]:
        lines.append(f"  {a['name']}  {a['media_type']}  {a['size']} bytes")
    lines.append(f"metadata ({len(info['metadata'])}):")
    for name, md in info["metadata"].items():
        lines.append(f"  {name}:")
        wk = max([0, *(len(k) for k in md)])
        for k, v in md.items():
            lines.append(f"    {k:<{wk}}  {v}")
    return "\n".join(lines) + "\n"


def mcap_attachment(path: Path, name: str) -> bytes:
    """The data of the attachment called ``name``."""
    with _Reader(path) as reader:
        for a in reader.iter_attachments():
            if a.name == name:
                return bytes(a.data)
    raise McapLogError(f"{path}: no attachment named {name}")


def mcap_inputs(path: Path) -> tuple[list[dict[str, Any]], dict[str, tuple[bytes, str | None]]]:
    """The files a logged run read: its records (key, path, SHA-256, attachment name) and
    ``provided`` for :class:`eatrun.inputs.InputReader` (absolute path -> (bytes, where)).

    Raises
    ------
    McapLogError
        An attachment a record names is missing, or differs from its recorded SHA-256.
    """
    from .inputs import check_copy

    meta = mcap_eatrun_metadata(path)
    try:
        records = json.loads(meta.get("inputs", "[]"))
    except ValueError:
        raise McapLogError(f"{path}: the '{METADATA_NAME}' metadata's inputs are not JSON") from None
    if not records:
        return [], {}
    with _Reader(path) as reader:
        data = {a.name: bytes(a.data) for a in reader.iter_attachments() if a.name.startswith("inputs/")}
    provided: dict[str, tuple[bytes, str | None]] = {}
    for rec in records:
        name = rec.get("copy")
        if name not in data:
            raise McapLogError(f"{path}: the run read {rec.get('key')} ({rec.get('path')}), but the log has no "
                               f"attachment {name}")
        try:
            check_copy(rec, data[name], f"{path}#{name}")
        except ValueError as exc:
            raise McapLogError(str(exc)) from None
        provided[rec["path"]] = (data[name], f"{path}#{name}")
    return records, provided


def mcap_scenario_text(path: Path) -> str:
    """The resolved scenario YAML stored in a log (attachment ``scenario.resolved.yaml``)."""
    return mcap_attachment(path, RESOLVED_ATTACHMENT).decode("utf-8")


def iter_mcap_json(path: Path, topics: Iterable[str] | None = None) -> Iterable[tuple[str, int, Any]]:
    """(topic, log_time ns, decoded JSON) of the messages of a log, in file order."""
    with _Reader(path) as reader:
        for _, channel, message in reader.iter_messages(topics=list(topics) if topics else None,
                                                        log_time_order=False):
            yield channel.topic, message.log_time, json.loads(message.data)


__all__ = ["McapLogError", "write_mcap", "write_mcap_from_folder", "read_mcap_columns", "inspect_mcap",
           "mcap_scenario_text", "mcap_attachment", "mcap_inputs", "mcap_eatrun_metadata", "iter_mcap_json", "is_mcap_file",
           "export_run", "EXPORT_FORMATS", "format_inspection", "SAMPLE_TOPICS"]
