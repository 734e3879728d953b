"""The run's MCAP log (``log.mcap``): every sample of ``timeseries.csv`` as JSON messages.

Layout (profile "", library ``eatrun <version>``, message encoding ``json``, schema encoding
``jsonschema``; log_time = publish_time = simulated time in integer ns, ``round(t * 1e9)``):

- per sample, in this order: ``/state`` (the plant state), ``/reference`` (r, the reference
  position at r and its first r-derivative ``x_des_dot``, ...), ``/input`` (demanded inputs
  and ``*_applied``), ``/error`` (position error ``e_x``, ...; the path error ``e_path`` and the
  schedule error ``e_sched_x``, ...; PVTOL: the whole flat-output error e_z = z - z_des,
  ``e_x``, ``e_x_dot``, ``e_x_ddot``, ``e_x_dddot``, same for y), ``/tracking`` (r, sigma, V,
  r_path, r_minus_t), and, only while a dynamic perturbation is active, ``/perturbation``
  (``F_wind_x``, ``F_wind_y``, ``<signal>_lag``, ``<signal>_delayed``, ``<state>_measured``: the
  perturbation columns of ``timeseries.csv``); every message carries its sample's ``t``;
- ``/events``: saturation on/off per clipped signal (at the sample where it starts / stops),
  divergence (status not ``completed``, at ``t_event``), end of run;
- ``/metrics``: one message at the end, the metrics dict of ``metrics.json``.

A value that is not finite is written as ``null`` and named in the message's ``nonfinite``
member (``{"u1": "Infinity"}``), so :func:`read_mcap_columns` rebuilds the CSV exactly. A
metadata record ``eatrun`` holds the provenance and the CSV column order; the resolved scenario
and the scenario as written are attachments ``scenario.resolved.yaml`` and
``scenario.source.yaml``, and every file the scenario read (:mod:`eatrun.util.inputs`) an
attachment ``inputs/<key>/<file name>`` of its bytes, listed (key, path, SHA-256) in the
metadata's ``inputs``, so that ``--rerun`` needs none of them.

Speed: a 7.5 s run at 1 ms is ~37,500 per-sample messages. Going through
``mcap.writer.Writer.add_message`` costs ~10 us a message (~0.4 s), so the file is assembled
here from the same record classes (:mod:`mcap.records`) with the message records and message
indexes packed in bulk. The output is byte-for-byte what ``mcap.writer.Writer`` (defaults:
chunked, 1 MiB chunks, zstd, all indexes, statistics, summary offsets, CRCs) writes for the
same calls, except that chunks are compressed at zstd level 1 (the Writer uses level 3, which
here is slower and larger); ``tests/test_mcaplog.py`` checks that. The chunks are compressed
in threads when there are several. The JSON text of the per-sample messages is made by one
``orjson`` serialisation of all their values (shortest round-trip text, the same formatter
as ``timeseries.csv``: :func:`eatrun.io.output.float_texts`) and one fill of a per-sample
template, not by formatting value by value (Python's ``repr`` costs ~1 us a float here).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eatrun import __version__
from eatrun.errors import EatrunError

LIBRARY = f"eatrun {__version__}"
METADATA_NAME = "eatrun"
RESOLVED_ATTACHMENT = "scenario.resolved.yaml"
SOURCE_ATTACHMENT = "scenario.source.yaml"
YAML_MEDIA_TYPE = "application/yaml"
INPUT_MEDIA_TYPE = "application/octet-stream"
"""Media type of the attachments of input files (their bytes as read; a waypoint CSV is text/csv
in spirit, but any file a scenario reads is stored as it was)."""
SAMPLE_TOPICS = ("/state", "/reference", "/input", "/error", "/tracking")
PERTURBATION_TOPIC = "/perturbation"
"""Per-sample channel of the active dynamic perturbations (wind force, lag states, delayed
signals, measured state), after the others; present only when a perturbation is active."""
CHUNK_SIZE = 1024 * 1024
"""mcap.writer.Writer's default chunk size (uncompressed bytes)."""
FORMAT_VERSION = "1"
MAX_REFERENCE_ORDER = 1
"""Highest r-derivative of the reference on /reference (the first: the reference velocity)."""
_JSON_SCHEMA = "https://json-schema.org/draft/2020-12/schema"
_MAGIC = b"\x89MCAP0\r\n"
_NONFINITE_TEXT = {"nan": "NaN", "inf": "Infinity", "-inf": "-Infinity"}
_NONFINITE_VALUE = {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}


def is_mcap_file(path: str | os.PathLike[str]) -> bool:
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
    """The :class:`eatrun.util.inputs.InputFile` s the scenario read (attachments ``inputs/<key>/<name>``)."""


def _plant(s: Any) -> Any:
    from eatrun.model.plants import PLANTS

    return PLANTS.get(s.plant.type).plant(s.plant)


_PATH_COLUMNS = {
    "e_path": "path error: distance to the path as a curve (closest point near r), signed: + left of the "
              "direction of travel (one-coordinate plant: x - x_des(r_path)), m",
    "r_path": "path parameter of the closest point of the path, s",
}


def _describe(name: str, plant_type: str, plant: Any) -> str:
    units = _PLANT_UNITS.get(plant_type, {})
    if name in _GENERIC:
        return _GENERIC[name]
    if name in units:
        what, unit = units[name]
        return f"{what}, {unit}"
    if name in _PATH_COLUMNS:
        return _PATH_COLUMNS[name]
    if name.startswith("e_sched_"):
        return f"schedule error: {name[8:]} - {name[8:]}_des(r(0) + t), the reference where trajectory tracking has it, m"
    if name.startswith("F_wind_"):
        return f"wind force along {name[7:]}, N"
    for state in plant.state_names:
        if name.startswith(f"{state}_dot_"):
            unit = units.get(state, ("", "state units"))[1]
            return f"term the perturbation {name[len(state) + 5:]} adds to d{state}/dt, ({unit})/s"
    for suffix, what in (("_lag", "actuator lag state: the lagged signal {}, before saturation"),
                         ("_delayed", "the delayed signal {} (the chain's value tau ago), before lag and saturation"),
                         ("_measured", "measured {} the controller and the rate law see (with sensor noise and "
                                       "measurement perturbations)")):
        base = name[: -len(suffix)]
        if name.endswith(suffix) and (base in plant.actuator_names or base in plant.state_names):
            unit = units.get(base, ("", "units of the signal"))[1]
            return what.format(base) + f", {unit}"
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
    from eatrun.util.xp import ARRAY

    n = cols["t"].shape
    if ref is None:
        from eatrun.model.paths import PATHS

        ref = PATHS.get(s.path.type)(s.path).flat(cols["r"], plant.path_order, ARRAY)
    reference: dict[str, np.ndarray] = {}
    for axis, p in zip(ref, plant.position_names):
        for k in range(1, min(len(axis), MAX_REFERENCE_ORDER + 1)):
            reference[f"{p}_des{_suffix(k)}"] = np.array(np.broadcast_to(np.asarray(axis[k], float), n))
    error: dict[str, np.ndarray] = {}
    if s.plant.type == "pvtol":
        from eatrun.model.plants.pvtol import state_to_flat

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
    custom = list(getattr(s.perturbations, "custom", {}))
    spec = [
        ("/state", "eatrun.State", "plant state q at the sample", list(plant.state_names)),
        ("/reference", "eatrun.Reference", "path parameter and reference position at r (and its r-derivatives)",
         ["r", *[f"{p}_des" for p in pos]]),
        ("/input", "eatrun.Input", "demanded inputs u (before perturbations) and applied actuator signals",
         [*plant.input_names, *[c for c in cols if c.endswith("_applied")]]),
        ("/error", "eatrun.Error", "position error p - p_des(r), path error and schedule error and, for the "
                                   "PVTOL, the flat-output error e_z = z - z_des(r) the controller acts on",
         [*[f"e_{p}" for p in pos], "e_path", *[f"e_sched_{p}" for p in pos]]),
        ("/tracking", "eatrun.Tracking", "tracking-rate regulation signals", ["r", "sigma", "V", "r_path"]),
        (PERTURBATION_TOPIC, "eatrun.Perturbation", "the active dynamic perturbations: wind force, actuator lag "
                                                    "states, delayed signals, measured (noisy) state, the terms "
                                                    "registered force perturbations add to q'",
         [c for c in cols if c.startswith("F_wind_") or c.endswith(("_lag", "_delayed", "_measured"))
          or any(c == f"{q}_dot_{k}" for q in plant.state_names for k in custom)]),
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
        if topic == PERTURBATION_TOPIC and len(tp.fields) <= 1:
            continue  # no perturbation active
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
    "settled": ("boolean", "completed, with the error below metrics.tolerance over at least the last "
                           "metrics.hold_time s"),
    "sigma_min": (_NUM, "smallest sigma, dimensionless"),
    "sigma_max": (_NUM, "largest sigma, dimensionless"),
    "path_iae": (_NUM, "integral of the path error (distance to the path as a curve), m s"),
    "path_rms": (_NUM, "root mean square of the path error, m"),
    "path_max_error": (_NUM, "largest path error, m"),
    "path_final_error": (_NUM, "last path error, m"),
    "schedule_iae": (_NUM, "integral of the schedule error ||p - p_des(r(0) + t)||, m s"),
    "schedule_rms": (_NUM, "root mean square of the schedule error, m"),
    "schedule_max_error": (_NUM, "largest schedule error, m"),
    "schedule_final_error": (_NUM, "last schedule error, m"),
    "max_abs_r_minus_t": (_NUM, "largest |r - t|, s"),
    "time_to_complete": (_NUM, "first time r reached the path's end with the position within metrics.tolerance "
                               "of its end point, s (null: never, or the path has no end)"),
    "saturation_time": ("number", "time during which any saturated signal is clipped, s"),
    "saturation_time_by_signal": ("object", "clipped time per saturated actuator signal, s"),
    "peak_inputs": ("object", "max |u| of each demanded input, in the input's units"),
    "min_y": (_NUM, "lowest y, m"),
    "min_z": (_NUM, "lowest z (the quadrotor's altitude), m"),
    "max_T_d": (_NUM, "largest thrust command T_d, N"),
    "min_T_d": (_NUM, "smallest thrust command T_d, N"),
    "nfev": ("integer", "right-hand-side evaluations of the solver"),
    "n_steps": ("integer", "solver steps"),
}
_METRICS_SCHEMA = {
    "$schema": _JSON_SCHEMA, "title": "eatrun.Metrics",
    "description": "summary metrics of the run (metrics.json; definitions in eatrun.analysis.metrics)", "type": "object",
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
