"""The scenario schema (pydantic) and its loader with file:line:col errors.

Loading goes: YAML (:mod:`eatrun.scenario.yamlio`, positions kept) -> ``--set`` overrides -> the plant's
defaults filled in -> names checked against the registries (with "did you mean") -> pydantic
validation (``extra="forbid"``, finite floats) -> cross-section checks. Every error becomes one
:class:`~eatrun.errors.ScenarioError` that names the file, line, column, dotted key, what is
wrong and what is allowed.

Defaults: the generic values below, overlaid with the plant module's ``DEFAULTS`` (the paper's
values for that plant). A section with a ``type`` (plant, controller, path) takes the defaults
of the type the user names, so changing ``path.type`` never drags in the old type's keys.
"""

from __future__ import annotations

import copy
from typing import Annotated, Any, Literal, Union, cast

import yaml
from pydantic import ConfigDict, Field, create_model, field_validator, model_validator

from eatrun.engine.simulate import SOLVERS
from eatrun.model.paths import PATHS
from eatrun.model.perturbations import PERTURBATIONS
from eatrun.model.plants import PLANTS
from eatrun.model.turbulence import DrydenConfig
from eatrun.util.inputs import InputFile, scenario_sha256
from eatrun.util.strict import Strict


def _union(classes: list[type]) -> Any:
    if len(classes) == 1:
        return classes[0]
    return Annotated[Union[tuple(classes)], Field(discriminator="type")]  # noqa: UP007


def registered_configs() -> tuple[tuple[type, ...], ...]:
    """The pydantic ``Config`` classes of every registered plant, controller, path and
    perturbation type (plugins included), in registry order; imports every component's module."""
    return (tuple(PLANTS.get(n).plant.Config for n in PLANTS),
            tuple(c.Config for n in PLANTS for c in PLANTS.get(n).controllers.values()),
            tuple(PATHS.get(n).Config for n in PATHS),
            tuple(PERTURBATIONS.get(n).Config for n in PERTURBATIONS))


def __getattr__(name: str) -> Any:
    """``PLANT_CONFIGS``, ``CONTROLLER_CONFIGS``, ``PATH_CONFIGS``: the configs of every registered
    component, computed on use (they import every component's module)."""
    slot = {"PLANT_CONFIGS": 0, "CONTROLLER_CONFIGS": 1, "PATH_CONFIGS": 2}.get(name)
    if slot is None:
        raise AttributeError(f"module 'eatrun.scenario.sections' has no attribute {name!r}")
    return list(registered_configs()[slot])


class TrackingConfig(Strict):
    method: str = Field("tt", description="one of the tracking-method registry names")
    k_sigma: float = Field(0.001, gt=0, description="K_sigma (paper: 0.001 for the PVTOL)")
    a_rt: float = Field(400.0, gt=0, description="A_rt of SDEAT (paper: 400 m^2/s^2 for the PVTOL)")
    k_pf: float = Field(20.0, gt=0, description="PF: rate k_pf (1/s) at which r is pulled back onto the "
                                                 "minimiser (dD/dr decays as exp(-k_pf t))")
    pf_window: float = Field(1.0, gt=0, description="PF: half-width of the local search around r, units of r "
                                                    "(s of reference)")
    pf_metric: Literal["lyapunov", "distance"] = Field(
        "lyapunov", description="PF: r minimises the controller's V (lyapunov) or the position distance")
    form: Literal["lyapunov", "section1"] = Field(
        "lyapunov", description="lyapunov: the general rate laws; section1: the paper's Section 1 "
                                "forms (integrator only)")


class InitialError(Strict):
    x: float = Field(0.0, description="initial x - x_des(r0), m")
    y: float = Field(0.0, description="initial y - y_des(r0), m")
    z: float = Field(0.0, description="initial z - z_des(r0), m (3D plants: the quadrotor)")
    theta: float = Field(0.0, description="initial heading theta - theta_des(r0), rad (unicycle only)")


class InitialConfig(Strict):
    mode: Literal["reference", "hover"] = Field(
        "reference", description="reference: on the reference's full state at r0, offset in position; "
                                 "hover: at rest, level, at the offset position")
    r0: float = Field(0.0, description="initial path parameter r(0)")
    error: InitialError = InitialError()


class SaturationConfig(Strict):
    enabled: bool = True
    limits: dict[str, tuple[float, float]] = Field(default_factory=dict,
                                                   description="actuator signal -> [lo, hi]")
    anti_windup: bool = Field(False, description="stop an integrating input at its clipped signal")
    require_feasible: bool = Field(
        True, description="refuse a scenario whose nominal reference needs inputs beyond these limits (PVTOL); "
                          "false for a deliberate study of a reference the limits cannot fly")

    @field_validator("limits")
    @classmethod
    def _ordered(cls, v: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        for name, (lo, hi) in v.items():
            if not lo < hi:
                raise ValueError(f"limits of '{name}' are reversed or empty: [{lo:g}, {hi:g}]; "
                                 "give [lo, hi] with lo < hi")
        return v


Axes = tuple[float, float] | tuple[float, float, float]
"""Two components (a planar plant's x, y) or three (a 3D plant's world x, y, z)."""


class WindConfig(Strict):
    """Wind: a force on a planar plant (the PVTOL, N) or a velocity for a plant whose drag
    sees the airspeed (the quadrotor, m/s, world x, y, z)."""

    force: tuple[float, float] = Field((0.0, 0.0), description="constant force (F_x, F_y) on the PVTOL, N")
    velocity: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="constant wind velocity (world x, y, z), m/s: quadrotor (acts through its drag)")
    gust_amplitude: Axes = Field((0.0, 0.0), description="sinusoidal gust amplitude per axis: N (PVTOL, x, y) or "
                                                         "m/s (quadrotor, x, y, z)")
    gust_period: float = Field(2.0, gt=0, description="gust period, s")
    random_std: Axes = Field((0.0, 0.0), description="std of the random wind per axis (N, or m/s for the quadrotor): "
                                                     "filtered white noise, seeded by `seed`")
    correlation_time: float = Field(0.5, gt=0, description="correlation time of the random force, s")
    sample_time: float = Field(0.01, gt=0, description="grid of the random force (linear in between), s")
    dryden: DrydenConfig | None = Field(
        None, description="Dryden turbulence (MIL-F-8785C / MIL-HDBK-1797, low altitude) added to the wind "
                          "velocity of a 3D plant (the quadrotor), seeded by `seed` (stream 3)")

    @field_validator("random_std")
    @classmethod
    def _nonnegative(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if min(v) < 0:
            raise ValueError("a standard deviation must be >= 0")
        return v


class SensorNoiseConfig(Strict):
    std: dict[str, float] = Field(default_factory=dict, description="state name -> std of its measurement "
                                                                    "noise (state units), seeded by `seed`")
    sample_time: float = Field(0.001, gt=0, description="noise sample spacing (linear in between), s")

    @field_validator("std")
    @classmethod
    def _nonnegative(cls, v: dict[str, float]) -> dict[str, float]:
        for name, std in v.items():
            if std < 0:
                raise ValueError(f"std of '{name}' must be >= 0")
        return v


def _positive_map(v: dict[str, float], what: str) -> dict[str, float]:
    for name, x in v.items():
        if not x > 0:
            raise ValueError(f"{what} of '{name}' must be > 0 s")
    return v


class PerturbationsConfig(Strict):
    delta: float | dict[str, float] = Field(
        0.0, description="input scale: applied = (1 + delta) demanded; a number for every input, "
                         "or a mapping per actuator signal")
    saturation: SaturationConfig = SaturationConfig()
    actuator_lag: dict[str, float] = Field(default_factory=dict, description="actuator signal -> time constant "
                                           "of a first-order lag, s")
    delay: dict[str, float] = Field(default_factory=dict, description="actuator signal -> transport delay, s")
    parameter_mismatch: dict[str, float] = Field(
        default_factory=dict, description="plant parameter -> relative error of the controller's model: the "
                                          "true plant has (1 + value) x the nominal value")
    wind: WindConfig | None = Field(None, description="force on the PVTOL: constant + gust + random")
    sensor_noise: SensorNoiseConfig | None = Field(None, description="Gaussian noise on the measured state")
    custom: dict[str, Any] = Field(
        default_factory=dict, description="registered (plugin) perturbations: type -> its settings, applied in "
                                          "the order written (eatrun list shows the registered types)")

    @field_validator("actuator_lag")
    @classmethod
    def _lag_positive(cls, v: dict[str, float]) -> dict[str, float]:
        return _positive_map(v, "time constant")

    @field_validator("delay")
    @classmethod
    def _delay_positive(cls, v: dict[str, float]) -> dict[str, float]:
        return _positive_map(v, "delay")

    @field_validator("parameter_mismatch")
    @classmethod
    def _mismatch_above_minus_one(cls, v: dict[str, float]) -> dict[str, float]:
        for name, x in v.items():
            if not x > -1.0:
                raise ValueError(f"mismatch of '{name}' must be > -1 (a positive true value)")
        return v

    @field_validator("delta")
    @classmethod
    def _above_minus_one(cls, v: float | dict[str, float]) -> float | dict[str, float]:
        values = v.values() if isinstance(v, dict) else [v]
        if any(d <= -1.0 for d in values):
            raise ValueError("delta must be > -1 (a scale 1 + delta > 0)")
        return v


class SimulationConfig(Strict):
    duration: float = Field(7.5, gt=0, description="simulated time, s")
    output_dt: float = Field(0.001, gt=0, description="output sample spacing, s")
    solver: str = Field("LSODA", description="scipy integrator: " + ", ".join(SOLVERS))
    rtol: float = Field(1e-8, gt=0, lt=1, description="relative tolerance")
    atol: float = Field(1e-10, gt=0, description="absolute tolerance")
    max_step: float | None = Field(None, gt=0, description="largest step, s (null: unlimited)")
    divergence_bound: float = Field(1e6, gt=0, description="|state| above this ends the run")
    max_steps: int = Field(100_000, gt=0, description="steps of the stepped solver after which the run ends "
                                                      "solver_failed (instead of crawling)")
    rhs: Literal["auto", "python", "compiled"] = Field(
        "auto", description="right-hand side inside LSODA: python, compiled (numba, where the loop is "
                            "covered), or auto (compiled once the process has loaded the kernels)")

    @model_validator(mode="after")
    def _steps(self) -> SimulationConfig:
        if self.output_dt > self.duration:
            raise ValueError(f"output_dt ({self.output_dt:g} s) is longer than the run "
                             f"({self.duration:g} s)")
        if self.duration / self.output_dt > 5e7:
            raise ValueError("more than 5e7 output samples; raise output_dt")
        return self


class MetricsConfig(Strict):
    tolerance: float = Field(0.05, gt=0, description="position-error norm for convergence (and for the end "
                                                      "point of time_to_complete), m")
    hold_time: float = Field(0.5, ge=0, description="settled: the error stays below the tolerance over at "
                                                    "least the last hold_time s of a completed run, s")
    window: tuple[float, float] | None = Field(
        None, description="[t0, t1], s: adds window_rms and window_max_error of the error, the path error and "
                          "the schedule error over t0 <= t <= t1")
    path_search: float | None = Field(
        None, gt=0, description="half-width of the closest-point search along the path around r, units of r "
                                "(s of reference); null: the whole curve (half a period of a periodic path, the "
                                "whole mission of a path with an end, the whole line)")

    @field_validator("window")
    @classmethod
    def _window(cls, v: tuple[float, float] | None) -> tuple[float, float] | None:
        if v is not None and not 0.0 <= v[0] < v[1]:
            raise ValueError(f"window [{v[0]:g}, {v[1]:g}] must satisfy 0 <= t0 < t1 (s)")
        return v


class OutputsConfig(Strict):
    csv: bool = True
    mcap: bool = True


class Scenario(Strict):
    """A complete, resolved scenario.

    Its ``plant``, ``controller`` and ``path`` are the validated configs of the component types
    the scenario names. This class holds the sections every scenario has; the model that
    validates (:func:`scenario_model`) is a subclass with the component configs in place, made
    for the types a scenario names (so loading a scenario imports only its components' modules)
    or, for the JSON schema, for every registered one. Its instances are :class:`Scenario`
    instances.
    """

    model_config = ConfigDict(defer_build=True)  # validated through scenario_model() only

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$", max_length=100,
                      description="letters, digits, '_', '-', '.'; names the run folder")
    description: str = ""
    plant: Strict
    controller: Strict
    path: Strict
    tracking: TrackingConfig = TrackingConfig()
    initial: InitialConfig = InitialConfig()
    perturbations: PerturbationsConfig = PerturbationsConfig()
    simulation: SimulationConfig = SimulationConfig()
    metrics: MetricsConfig = MetricsConfig()
    outputs: OutputsConfig = OutputsConfig()
    seed: int | None = Field(None, ge=0, description="seed of every random draw in the run")

    def __reduce__(self) -> Any:
        """Pickled by the component types it was made for (rebuilt by :func:`scenario_model` in
        the unpickling process, which must know the same types: a plugin's, loaded)."""
        types = _TYPES_OF.get(type(self), False)
        if types is False:
            return super().__reduce__()
        return (_unpickle, (types, self.__getstate__()))


GENERIC_DEFAULTS: dict[str, Any] = {
    "tracking": {"method": "tt"},
    "initial": {"mode": "reference", "r0": 0.0, "error": {"x": 0.0, "y": 0.0}},
    "perturbations": {"delta": 0.0},
    "simulation": {},
    "metrics": {},
    "outputs": {},
}
TOP_KEYS = list(Scenario.model_fields)

ComponentTypes = tuple[str, str, str, tuple[str, ...]]
"""The component types a scenario names: (plant.type, controller.type, path.type, the keys of
``perturbations.custom``)."""

_MODELS: dict[tuple[tuple[type, ...], ...], type[Scenario]] = {}
"""Component configs -> the scenario model validating them (built once each)."""
_TYPES_OF: dict[type, ComponentTypes | None] = {}
"""A scenario model -> the component types it was made for (None: every registered one)."""


def _named_configs(types: ComponentTypes) -> tuple[tuple[type, ...], ...]:
    """The configs of the component types ``types`` names, slot by slot; a slot whose name is
    not registered (or a controller not of that plant) gets every registered config, as
    :func:`registered_configs` gives."""
    plant, controller, path, custom = types
    spec = PLANTS.get(plant) if isinstance(plant, str) and plant in PLANTS else None
    every: tuple[tuple[type, ...], ...] | None = None

    def fallback(slot: int) -> tuple[type, ...]:
        nonlocal every
        every = every or registered_configs()
        return every[slot]

    return ((spec.plant.Config,) if spec is not None else fallback(0),
            (spec.controllers[controller].Config,) if spec is not None and isinstance(controller, str)
            and controller in spec.controllers else fallback(1),
            (PATHS.get(path).Config,) if isinstance(path, str) and path in PATHS else fallback(2),
            tuple(PERTURBATIONS.get(n).Config for n in PERTURBATIONS if n in custom))


def scenario_model(types: ComponentTypes | None = None) -> type[Scenario]:
    """The scenario model (a subclass of :class:`Scenario`) of the component types ``types``
    names, or with None of every component registered now (plugins' included: the JSON schema,
    :func:`eatrun.scenario.jsonschema.schema`).

    Its ``plant``, ``controller`` and ``path`` fields take the configs of those types (a
    discriminated union on ``type`` when there are several) and its ``perturbations.custom``
    values those of the registered perturbation types (of ``types``: the ones it names); built
    once per set of configs. Validation and error mapping use the model of the scenario's own
    types (:func:`scenario_model_for`), so a scenario imports only the modules of its own
    plant, controller and path; the types are checked against the registries before (with
    "did you mean"), so the model of the named types validates as the model of all of them would."""
    key = registered_configs() if types is None else _named_configs(types)
    model = _MODELS.get(key)
    if model is None:
        plants, controllers, paths, perturbations = key
        section: type[PerturbationsConfig] = PerturbationsConfig
        if perturbations:
            section = create_model(
                "PerturbationsConfig", __base__=PerturbationsConfig, __doc__=PerturbationsConfig.__doc__,
                custom=(dict[str, _union(list(perturbations))],  # type: ignore[misc]
                        Field(default_factory=dict, description=PerturbationsConfig.model_fields["custom"].description)))
        model = cast(type[Scenario], create_model(
            "Scenario", __base__=Scenario, __doc__=Scenario.__doc__, __config__=None,
            plant=(_union(list(plants)), ...), controller=(_union(list(controllers)), ...),
            path=(_union(list(paths)), ...), perturbations=(section, section())))
        _MODELS[key] = model
    _TYPES_OF.setdefault(model, types)
    return model


def scenario_model_for(data: Any) -> type[Scenario]:
    """:func:`scenario_model` of the component types a scenario mapping names (its ``plant``,
    ``controller``, ``path`` ``type`` and ``perturbations.custom`` keys)."""
    def tag(section: str) -> Any:
        sec = data.get(section) if isinstance(data, dict) else None
        return sec.get("type") if isinstance(sec, dict) else None

    perturbations = data.get("perturbations") if isinstance(data, dict) else None
    custom = perturbations.get("custom") if isinstance(perturbations, dict) else None
    return scenario_model((tag("plant"), tag("controller"), tag("path"),
                           tuple(str(k) for k in custom) if isinstance(custom, dict) else ()))


def _unpickle(types: ComponentTypes | None, state: Any) -> Scenario:
    model = scenario_model(types)
    obj = model.__new__(model)
    obj.__setstate__(state)
    return obj


_ATOMS = (str, int, float, bool, type(None))


def _copy(v: Any) -> Any:
    """A deep copy of YAML data (mappings, lists, scalars); scalars are shared, being immutable."""
    if isinstance(v, _ATOMS):
        return v
    if isinstance(v, dict):
        return {k: _copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_copy(x) for x in v]
    return copy.deepcopy(v)


def deep_merge(base: Any, over: Any) -> Any:
    """``over`` laid over ``base``: mappings merge key by key, anything else replaces (copied)."""
    if isinstance(base, dict) and isinstance(over, dict):
        out = {k: _copy(v) for k, v in base.items()}
        for k, v in over.items():
            out[k] = deep_merge(base[k], v) if k in base else _copy(v)
        return out
    return _copy(over)


class LoadedScenario:
    """A validated scenario with where it came from (for provenance and error messages).

    Attributes
    ----------
    scenario
        The resolved scenario.
    source
        The scenario file (or a name such as ``<string>``).
    text
        Its text, as read.
    overrides
        The ``--set`` overrides applied.
    inputs
        Key -> :class:`eatrun.util.inputs.InputFile` of every file the scenario read (``path.file``),
        with its bytes: runs copy and embed them, and reloads (``with_overrides``, workers) reuse
        them instead of the disk.
    base_dir
        The folder relative file names of the text are taken from (the scenario file's), or None
        (the current directory).
    provenance
        More entries for the run folder's ``manifest.json`` and the log's metadata about where the
        scenario came from: ``{"rerun_of": {...}}`` for a scenario replayed from an earlier run
        (:func:`eatrun.io.runs.load_for_rerun`), else empty.
    """

    def __init__(self, scenario: Scenario, source: str, text: str, overrides: list[str],
                 inputs: dict[str, InputFile] | None = None, base_dir: str | None = None,
                 provenance: dict[str, Any] | None = None) -> None:
        self.scenario = scenario
        self.source = source
        self.text = text
        self.overrides = overrides
        self.inputs = dict(inputs or {})
        self.base_dir = base_dir
        self.provenance = dict(provenance or {})

    def resolved_yaml(self) -> str:
        """:func:`dump_scenario` of :attr:`scenario` (made once per scenario object: the run folder's
        ``scenario.resolved.yaml`` and the log's attachment are the same text)."""
        cached = self.__dict__.get("_resolved")
        if cached is None or cached[0] is not self.scenario:
            cached = self._resolved = (self.scenario, dump_scenario(self.scenario))
        return cached[1]

    def sha256(self) -> str:
        """The scenario hash: of the text and of every file it read (:func:`eatrun.util.inputs.scenario_sha256`)."""
        return scenario_sha256(self.text, self.inputs)


def dump_scenario(s: Scenario) -> str:
    """The resolved scenario as YAML (``scenario.resolved.yaml``); ``perturbations.custom`` only
    when it names a registered perturbation (so a run without one writes what it always did)."""
    data = s.model_dump(mode="json")
    if not data["perturbations"].get("custom"):
        data["perturbations"].pop("custom", None)
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, allow_unicode=True, width=100)
