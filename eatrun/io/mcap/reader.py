"""Reading ``log.mcap`` back: columns, attachments, metadata, inspection and export
(see :mod:`eatrun.io.mcap`).
"""

from __future__ import annotations

import json
import os
import struct
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import zstandard
from mcap.exceptions import McapError
from mcap.reader import make_reader

from eatrun.io.mcap.schemas import (  # noqa: F401 (is_mcap_file: re-exported)
    _MAGIC,
    _NONFINITE_VALUE,
    METADATA_NAME,
    RESOLVED_ATTACHMENT,
    McapLogError,
    is_mcap_file,
)
from eatrun.io.mcap.writer import write_mcap_from_folder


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
    from eatrun.errors import OutputError
    from eatrun.io.output import write_csv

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
    ``provided`` for :class:`eatrun.util.inputs.InputReader` (absolute path -> (bytes, where)).

    Raises
    ------
    McapLogError
        An attachment a record names is missing, or differs from its recorded SHA-256.
    """
    from eatrun.util.inputs import check_copy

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

