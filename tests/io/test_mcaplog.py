"""Tests of eatrun.io.mcap: the run's MCAP log, read back with the mcap library's reader."""

from __future__ import annotations

import io
import json
import math
import shutil
import subprocess
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import mcap.writer
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

jsonschema = pytest.importorskip("jsonschema")

from eatrun import __version__
from eatrun.analysis.metrics import clipped_mask, compute_metrics
from eatrun.io import mcap as mcaplog
from eatrun.io.mcap import writer as mcap_writer
from eatrun.io.output import read_csv, write_csv
from eatrun.io.runs import simulate_to_folder
from eatrun.io.timeseries import columns
from eatrun.scenario.build import run
from eatrun.scenario.load import load_scenario_text

PVTOL = ("name: t\nplant: {type: pvtol}\n", ["simulation.duration=0.5", "tracking.method=ndeat"])
INTEGRATOR = ("name: i\nplant: {type: integrator}\n", ["simulation.duration=2", "tracking.method=sdeat"])
DIVERGED = ("name: d\nplant: {type: integrator}\n",
            ["simulation.divergence_bound=2.0", "simulation.duration=5", "tracking.method=tt"])


class Logged(SimpleNamespace):
    loaded: Any
    res: Any
    cols: dict[str, np.ndarray]
    csv: dict[str, np.ndarray]
    metrics: dict[str, Any]
    path: Path


def _log(tmp: Path, text: str, overrides: list[str]) -> Logged:
    loaded = load_scenario_text(text, overrides=overrides)
    res = run(loaded.scenario)
    cols = columns(res)
    metrics = compute_metrics(res, loaded.scenario.metrics.tolerance)
    write_csv(tmp / "timeseries.csv", cols)
    path = tmp / "log.mcap"
    mcaplog.write_mcap(path, loaded, res, cols, metrics)
    return Logged(loaded=loaded, res=res, cols=cols, csv=read_csv(tmp / "timeseries.csv"), metrics=metrics,
                  path=path)


@pytest.fixture(scope="module")
def pvtol(tmp_path_factory: pytest.TempPathFactory) -> Logged:
    return _log(tmp_path_factory.mktemp("pvtol"), *PVTOL)


@pytest.fixture(scope="module")
def integrator(tmp_path_factory: pytest.TempPathFactory) -> Logged:
    return _log(tmp_path_factory.mktemp("integrator"), *INTEGRATOR)


@pytest.fixture(scope="module")
def diverged(tmp_path_factory: pytest.TempPathFactory) -> Logged:
    return _log(tmp_path_factory.mktemp("diverged"), *DIVERGED)


@pytest.fixture(params=["pvtol", "integrator", "diverged"])
def logged(request: pytest.FixtureRequest) -> Logged:
    return request.getfixturevalue(request.param)


def _read(path: Path) -> tuple[Any, Any, list[tuple[Any, Any, Any]]]:
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        messages = list(reader.iter_messages(log_time_order=False))
    return header, summary, messages


def _same(a: Any, b: Any) -> bool:
    """Equal as floats, NaN equal to NaN, -0.0 distinct from 0.0 (bit-level equality)."""
    a, b = np.float64(a), np.float64(b)
    return bool(a.tobytes() == b.tobytes()) or bool(np.isnan(a) and np.isnan(b))


def _equal_columns(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return list(a) == list(b) and all(
        a[k].shape == b[k].shape and np.array_equal(a[k], b[k], equal_nan=True)
        and np.array_equal(np.signbit(a[k]), np.signbit(b[k])) for k in a)


# --------------------------------------------------------------------------------------------


def test_every_message_is_json_valid_for_its_schema_and_equals_the_csv(logged: Logged) -> None:
    header, summary, messages = _read(logged.path)
    assert header.profile == ""
    assert header.library == f"eatrun {__version__}"
    validators: dict[int, Any] = {}
    rows: dict[str, int] = {}
    t = logged.cols["t"]
    last = -1
    for schema, channel, message in messages:
        assert channel.topic.startswith("/")
        assert channel.message_encoding == "json"
        assert schema is not None and schema.encoding == "jsonschema"
        if schema.id not in validators:
            doc = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(doc)
            for name, prop in doc.get("properties", {}).items():
                assert prop.get("description"), f"{schema.name}.{name} has no description"
            validators[schema.id] = jsonschema.Draft202012Validator(doc)
        assert message.log_time == message.publish_time
        assert message.log_time >= last, "messages out of log_time order in the file"
        last = message.log_time
        text = message.data.decode()
        assert "NaN" not in text and "Infinity" not in text.replace('"Infinity"', "")
        d = json.loads(message.data)
        validators[schema.id].validate(d)
        if channel.topic in mcaplog.SAMPLE_TOPICS:
            k = rows.get(channel.topic, 0)
            rows[channel.topic] = k + 1
            assert d["t"] == t[k] and message.log_time == round(t[k] * 1e9)
            for name, value in d.items():
                if name in logged.cols:
                    assert _same(value, logged.cols[name][k]), (channel.topic, name, k)
                    assert _same(value, logged.csv[name][k]), (channel.topic, name, k)
            if channel.topic == "/tracking":
                assert _same(d["r_minus_t"], logged.cols["r"][k] - t[k])
            if channel.topic == "/reference":
                assert all(f"{p}_des_dot" in d for p in logged.res.loop.plant.position_names)
    assert rows == {tp: len(t) for tp in mcaplog.SAMPLE_TOPICS}
    covered = set()
    for schema in summary.schemas.values():
        covered |= set(json.loads(schema.data).get("properties", {}))
    assert set(logged.cols) <= covered


def test_summary_statistics_and_indexes_agree_with_the_messages(logged: Logged) -> None:
    _, summary, messages = _read(logged.path)
    st = summary.statistics
    assert st.message_count == len(messages)
    counts: dict[int, int] = {}
    for _, channel, _ in messages:
        counts[channel.id] = counts.get(channel.id, 0) + 1
    assert dict(st.channel_message_counts) == counts
    limits = logged.loaded.scenario.perturbations.saturation.enabled  # the integrator's is off
    assert st.channel_count == len(summary.channels) == 7 + 3 + limits  # + /tf, /scene, /scene/path (, /limits)
    assert st.schema_count == len(summary.schemas) == 7 + 2 + limits  # /scene and /scene/path share theirs
    assert st.attachment_count == 2 and st.metadata_count == 1
    n = len(logged.cols["t"])
    by_topic = {summary.channels[cid].topic: c for cid, c in counts.items()}
    assert all(by_topic[tp] == n for tp in mcaplog.SAMPLE_TOPICS)
    assert by_topic["/metrics"] == 1
    t_end = logged.res.t_event if logged.res.t_event is not None else logged.cols["t"][-1]
    assert st.message_start_time == round(logged.cols["t"][0] * 1e9) == 0
    assert st.message_end_time == round(max(t_end, logged.cols["t"][-1]) * 1e9)
    assert st.chunk_count == len(summary.chunk_indexes) >= 1
    for ci in summary.chunk_indexes:
        assert ci.compression == "zstd" and ci.compressed_size < ci.uncompressed_size
        assert ci.message_index_offsets and ci.message_index_length > 0
    assert [a.name for a in summary.attachment_indexes] == [mcaplog.RESOLVED_ATTACHMENT, mcaplog.SOURCE_ATTACHMENT]
    assert [m.name for m in summary.metadata_indexes] == ["eatrun"]


def test_message_indexes_point_at_their_messages(logged: Logged) -> None:
    """Every chunk's message index entries name a message record of that channel and log time."""
    import struct

    import zstandard
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader

    _, summary, messages = _read(logged.path)
    entries = 0
    with open(logged.path, "rb") as f:
        for ci in summary.chunk_indexes:
            f.seek(ci.chunk_start_offset)
            chunk = next(StreamReader(f, skip_magic=True, emit_chunks=True, validate_crcs=True).records)
            assert isinstance(chunk, Chunk) and chunk.message_start_time == ci.message_start_time
            data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
            assert len(data) == ci.uncompressed_size
            times = []
            for channel_id, offset in ci.message_index_offsets.items():
                f.seek(offset)
                index = next(StreamReader(f, skip_magic=True).records)
                assert isinstance(index, MessageIndex) and index.channel_id == channel_id
                for log_time, at in index.records:
                    op, _, ch, _, lt, pt = struct.unpack_from("<BQHIQQ", data, at)
                    assert (op, ch, lt, pt) == (0x05, channel_id, log_time, log_time)
                    times.append(lt)
                    entries += 1
            assert min(times) == ci.message_start_time and max(times) == ci.message_end_time
    assert entries == len(messages)


def test_attachments_and_metadata(pvtol: Logged) -> None:
    with open(pvtol.path, "rb") as f:
        reader = make_reader(f)
        attachments = {a.name: a for a in reader.iter_attachments()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    resolved = attachments[mcaplog.RESOLVED_ATTACHMENT]
    assert resolved.media_type == "application/yaml"
    assert resolved.data.decode() == pvtol.loaded.resolved_yaml()
    assert attachments[mcaplog.SOURCE_ATTACHMENT].data.decode() == pvtol.loaded.text
    text = mcaplog.mcap_scenario_text(pvtol.path)
    assert text == pvtol.loaded.resolved_yaml()
    assert load_scenario_text(text).scenario == pvtol.loaded.scenario
    meta = metadata["eatrun"]
    assert meta["eatrun_version"] == __version__
    assert (meta["scenario"], meta["method"], meta["plant"]) == ("t", "ndeat", "pvtol")
    assert isinstance(json.loads(meta["command"]), list)
    assert json.loads(meta["columns"]) == list(pvtol.cols)
    assert json.loads(meta["overrides"]) == PVTOL[1]
    assert meta["status"] == "completed"


def test_read_mcap_columns_rebuilds_the_csv_exactly(logged: Logged) -> None:
    got = mcaplog.read_mcap_columns(logged.path)
    assert _equal_columns(got, logged.cols)
    assert _equal_columns(got, logged.csv)


def test_inspect_mcap(pvtol: Logged) -> None:
    info = mcaplog.inspect_mcap(pvtol.path)
    n = len(pvtol.cols["t"])
    chans = {c["topic"]: c for c in info["channels"]}
    assert list(chans) == [*mcaplog.SAMPLE_TOPICS, "/events", "/metrics", "/tf", "/scene", "/scene/path", "/limits"]
    assert all(chans[tp]["message_count"] == n for tp in mcaplog.SAMPLE_TOPICS)
    assert chans["/state"]["schema"] == "eatrun.State"
    assert info["message_count"] == sum(c["message_count"] for c in info["channels"])
    assert info["time_range"]["start_s"] == 0.0 and info["time_range"]["end_s"] == pytest.approx(0.5)
    assert info["metadata"]["eatrun"]["scenario"] == "t"
    assert [a["name"] for a in info["attachments"]] == [mcaplog.RESOLVED_ATTACHMENT, mcaplog.SOURCE_ATTACHMENT]


def _topic(path: Path, topic: str) -> list[tuple[int, dict[str, Any]]]:
    return [(lt, d) for tp, lt, d in mcaplog.iter_mcap_json(path, [topic]) if tp == topic]


def test_events_and_metrics(pvtol: Logged) -> None:
    events = _topic(pvtol.path, "/events")
    t = pvtol.cols["t"]
    expected = []
    for name, mask in clipped_mask(pvtol.res).items():
        prev = False
        for k, now in enumerate(mask.tolist()):
            if now != prev:
                expected.append((k, "saturation_on" if now else "saturation_off", name))
            prev = now
    assert expected, "the PVTOL test run is expected to saturate"
    sat = [(lt, d) for lt, d in events if d["event"].startswith("saturation")]
    assert sorted((d["t"], d["event"], d["signal"]) for _, d in sat) == sorted(
        (t[k], e, s) for k, e, s in expected)
    assert all(lt == round(d["t"] * 1e9) for lt, d in sat)
    assert events[-1][1]["event"] == "end" and events[-1][1]["status"] == "completed"
    assert not [d for _, d in events if d["event"] == "divergence"]
    (lt, metrics), = _topic(pvtol.path, "/metrics")
    assert metrics == json.loads(json.dumps(pvtol.metrics))
    assert lt == events[-1][0] == round(t[-1] * 1e9)


def test_pvtol_error_holds_the_flat_output_error(pvtol: Logged) -> None:
    from eatrun.model.plants.pvtol import state_to_flat
    from eatrun.util.xp import ARRAY

    s = pvtol.res.signals
    zx, zy = state_to_flat(s.q, pvtol.loaded.scenario.plant, ARRAY)
    X, Y = s.ref
    msgs = _topic(pvtol.path, "/error")
    for k in (0, len(msgs) // 2, len(msgs) - 1):
        d = msgs[k][1]
        for name, z, ref in (("x", zx, X), ("y", zy, Y)):
            for i, suffix in enumerate(("", "_dot", "_ddot", "_dddot")):
                assert d[f"e_{name}{suffix}"] == pytest.approx(float(np.broadcast_to(z[i] - ref[i], s.r.shape)[k]),
                                                               rel=1e-12, abs=1e-12)


def test_a_diverged_run_records_a_divergence_event(diverged: Logged) -> None:
    res = diverged.res
    assert res.status == "diverged" and res.t_event is not None
    events = _topic(diverged.path, "/events")
    div = [(lt, d) for lt, d in events if d["event"] == "divergence"]
    assert len(div) == 1
    lt, d = div[0]
    assert d["t"] == res.t_event and d["status"] == "diverged" and d["message"] == res.message
    assert lt == round(res.t_event * 1e9) >= round(diverged.cols["t"][-1] * 1e9)
    assert events[-1][1]["event"] == "end" and events[-1][1]["status"] == "diverged"
    assert mcaplog.inspect_mcap(diverged.path)["metadata"]["eatrun"]["status"] == "diverged"


def test_non_finite_values_are_null_and_read_back(pvtol: Logged, tmp_path: Path) -> None:
    cols = {k: v.copy() for k, v in pvtol.cols.items()}
    cols["u1"][3] = math.inf
    cols["u1"][4] = math.nan
    cols["V"][5] = -math.inf
    metrics = dict(pvtol.metrics, iae=math.nan)
    path = tmp_path / "log.mcap"
    mcaplog.write_mcap(path, pvtol.loaded, pvtol.res, cols, metrics)
    _, summary, messages = _read(path)
    validators = {sid: jsonschema.Draft202012Validator(json.loads(s.data)) for sid, s in summary.schemas.items()}
    seen = {}
    for schema, channel, message in messages:
        d = json.loads(message.data)  # strict JSON: no NaN / Infinity tokens
        json.loads(message.data, parse_constant=lambda c: pytest.fail(f"{c} in {channel.topic}"))
        validators[schema.id].validate(d)
        if "nonfinite" in d:
            seen[(channel.topic, d["t"])] = d["nonfinite"]
        if channel.topic == "/metrics":
            assert d["iae"] is None
    t = pvtol.cols["t"]
    assert seen[("/input", t[3])] == {"u1": "Infinity"}
    assert seen[("/input", t[4])] == {"u1": "NaN"}
    assert seen[("/tracking", t[5])] == {"V": "-Infinity"}
    assert _equal_columns(mcaplog.read_mcap_columns(path), cols)


def test_an_interrupted_write_leaves_no_file(pvtol: Logged, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(data: bytes) -> bytes:
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(mcap_writer, "_compress", boom)
    path = tmp_path / "log.mcap"
    with pytest.raises(RuntimeError, match="disk on fire"):
        mcaplog.write_mcap(path, pvtol.loaded, pvtol.res, pvtol.cols, pvtol.metrics)
    assert list(tmp_path.iterdir()) == []
    path.write_bytes(b"old")  # an existing log is left as it was
    with pytest.raises(RuntimeError):
        mcaplog.write_mcap(path, pvtol.loaded, pvtol.res, pvtol.cols, pvtol.metrics)
    assert path.read_bytes() == b"old" and list(tmp_path.iterdir()) == [path]


def _reference_bytes(log: Any, chunk_size: int) -> bytes:
    """The same log through mcap.writer.Writer's public API."""
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=chunk_size)
    w.start(profile="", library=mcaplog.LIBRARY)
    for name, data in log.schemas:
        w.register_schema(name, "jsonschema", data)
    for topic, sid in log.channels:
        w.register_channel(topic, "json", sid)
    for name, md in log.metadata:
        w.add_metadata(name, md)
    for name, media_type, data in log.attachments:
        w.add_attachment(0, 0, name, media_type, data)
    for c, lt, d in zip(log.channel_ids, log.log_times, log.data):
        w.add_message(c, lt, d, lt)
    w.finish()
    return buf.getvalue()


@pytest.mark.parametrize("chunk_size", [mcaplog.CHUNK_SIZE, 20_000, 1])
def test_the_container_is_what_mcap_writer_writes(pvtol: Logged, monkeypatch: pytest.MonkeyPatch,
                                                  chunk_size: int) -> None:
    log = mcap_writer._build_log(mcap_writer._run_from_result(pvtol.loaded, pvtol.res, pvtol.cols, pvtol.metrics))
    ours = io.BytesIO()
    mcap_writer._write_container(ours, log, chunk_size=chunk_size)
    # the only deliberate difference: zstd level 1 instead of the Writer's default level 3
    monkeypatch.setattr(mcap.writer, "zstandard", SimpleNamespace(compress=mcap_writer._compress))
    assert ours.getvalue() == _reference_bytes(log, chunk_size)


def test_write_mcap_from_folder_rebuilds_the_same_messages(tmp_path: Path) -> None:
    loaded = load_scenario_text(PVTOL[0], overrides=PVTOL[1])
    folder = simulate_to_folder(loaded, tmp_path / "run", command=["eatrun", "simulate", "x.yaml"]).folder
    original = folder / "log.mcap"
    kept = original.rename(tmp_path / "original.mcap")
    out = mcaplog.write_mcap_from_folder(folder)
    assert out == original and out.is_file()
    _, _, a = _read(kept)
    _, _, b = _read(out)
    assert [(c.topic, m.log_time, m.data) for _, c, m in a] == [(c.topic, m.log_time, m.data) for _, c, m in b]
    assert _equal_columns(mcaplog.read_mcap_columns(out), read_csv(folder / "timeseries.csv"))
    info = mcaplog.inspect_mcap(out)
    assert info["metadata"]["eatrun"]["origin"] == "export"
    assert json.loads(info["metadata"]["eatrun"]["command"]) == ["eatrun", "simulate", "x.yaml"]
    assert mcaplog.mcap_scenario_text(out) == loaded.resolved_yaml()


def test_write_mcap_from_folder_needs_the_csv(tmp_path: Path) -> None:
    loaded = load_scenario_text(INTEGRATOR[0], overrides=[*INTEGRATOR[1], "outputs.csv=false"])
    folder = simulate_to_folder(loaded, tmp_path / "run").folder
    with pytest.raises(mcaplog.McapLogError, match="timeseries.csv"):
        mcaplog.write_mcap_from_folder(folder)


def test_reading_something_else_is_a_clear_error(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(mcaplog.McapLogError, match="not an MCAP file"):
        mcaplog.read_mcap_columns(junk)
    with pytest.raises(mcaplog.McapLogError, match="cannot open"):
        mcaplog.inspect_mcap(tmp_path / "missing.mcap")
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(mcaplog.McapLogError, match="not an eatrun log"):
        mcaplog.read_mcap_columns(foreign)
    with pytest.raises(mcaplog.McapLogError, match="no attachment"):
        mcaplog.mcap_scenario_text(foreign)


def test_mcap_doctor_accepts_the_log(pvtol: Logged, diverged: Logged) -> None:
    exe = shutil.which("mcap")
    if exe is None:
        pytest.skip("the Go mcap CLI ('mcap doctor') is not on PATH; install it to run this independent check")
    for path in (pvtol.path, diverged.path):
        proc = subprocess.run([exe, "doctor", str(path)], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "error" not in (proc.stdout + proc.stderr).lower(), proc.stdout + proc.stderr

