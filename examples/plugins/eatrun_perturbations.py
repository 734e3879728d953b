"""An eatrun plugin of perturbations, one of each kind, for any plant:

- ``dead_zone`` (actuator): the actuator signal a reaches the plant as
  DZ(a) = a - clip(a, -w, w), zero inside the band |a| <= w and shifted by w outside it (an
  actuator with static friction or backlash in its drive: a valve, a motor at low command);
- ``sensor_bias`` (measurement): the controller (and the rate law) see q_i + b_i, a constant
  offset of a sensor (a miscalibrated position fix);
- ``disturbance`` (force): a step d_i added to the derivative of state i from ``start`` s on (a
  constant load or push: on a velocity state, an acceleration in m/s^2).

Each is named under ``perturbations.custom`` of a scenario, for example::

    perturbations:
      custom:
        dead_zone: {width: {u: 0.2}}        # the integrator's input, m/s
        sensor_bias: {bias: {x: 0.05}}      # m
        disturbance: {rate: {vx: 0.3}, start: 2.0}   # the double integrator's vx, m/s^2

Use it with ``eatrun --plugin examples/plugins/eatrun_perturbations.py simulate ...``,
``plugins=[...]`` in the Python API, or install ``examples/plugins`` (an ``eatrun.plugins``
entry point calls :func:`register`).

On the integrator x' = u with u = u_des - K_p e (TT, u_des constant), each has a closed form
(``tests/model/test_custom_perturbations.py`` checks them): with a dead zone of width w and
u > w throughout, e(t) = (e0 + w/K_p) exp(-K_p t) - w/K_p; with a bias b on x,
e(t) = (e0 + b) exp(-K_p t) - b; with a disturbance d on x' from t0 on,
e(t) = e0 exp(-K_p t) for t < t0 and then e(t0) exp(-K_p (t - t0)) + (d/K_p)(1 - exp(-K_p (t - t0))).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import Field, field_validator

from eatrun.model.plugins import RegisteredPerturbation, register_perturbation
from eatrun.util.strict import Strict
from eatrun.util.xp import clip, where

# ----------------------------------------------------------------------------------- kernel functions
# p: one value per actuator signal (dead_zone) or per plant state (sensor_bias, disturbance, then start).


def dead_zone_kernel(p: Any, o: int, t: Any, q: Any, a: Any) -> tuple[Any, ...]:
    """a_i - clip(a_i, -w_i, w_i) where w_i = p[o + i] > 0; the other signals unchanged."""
    out = []
    for i in range(len(a)):
        w = p[o + i]
        out.append(a[i] if w == 0.0 else a[i] - clip(a[i], -w, w))
    return tuple(out)


def sensor_bias_kernel(p: Any, o: int, t: Any, q: Any) -> tuple[Any, ...]:
    """q_i + b_i, b_i = p[o + i]."""
    return tuple(q[i] + p[o + i] if p[o + i] != 0.0 else q[i] for i in range(len(q)))


def disturbance_kernel(p: Any, o: int, t: Any, q: Any, a: Any) -> tuple[Any, ...]:
    """d_i = p[o + i] for t >= start = p[o + n], else 0 (n: the number of states)."""
    n = len(q)
    on = t >= p[o + n]
    return tuple(where(on, p[o + i], 0.0 * p[o + i]) for i in range(n))


# ----------------------------------------------------------------------------------- configs


def _nonnegative(v: dict[str, float], what: str) -> dict[str, float]:
    for name, x in v.items():
        if x < 0:
            raise ValueError(f"{what} of '{name}' must be >= 0")
    return v


class DeadZoneConfig(Strict):
    type: Literal["dead_zone"] = "dead_zone"
    width: dict[str, float] = Field(description="actuator signal -> half-width w of its dead zone, units of the "
                                                "signal (>= 0): |a| <= w gives 0, else a -/+ w")

    @field_validator("width")
    @classmethod
    def _width(cls, v: dict[str, float]) -> dict[str, float]:
        return _nonnegative(v, "width")


class SensorBiasConfig(Strict):
    type: Literal["sensor_bias"] = "sensor_bias"
    bias: dict[str, float] = Field(description="state -> constant added to its measurement, state units")


class DisturbanceConfig(Strict):
    type: Literal["disturbance"] = "disturbance"
    rate: dict[str, float] = Field(description="state -> constant added to its derivative, state units per s "
                                               "(on a velocity, an acceleration)")
    start: float = Field(0.0, ge=0, description="time the disturbance starts, s (a step)")


# ----------------------------------------------------------------------------------- classes


def _per(names: Sequence[str], values: dict[str, float]) -> list[float]:
    return [float(values.get(n, 0.0)) for n in names]


@dataclass(frozen=True)
class DeadZone(RegisteredPerturbation):
    """DZ(a) = a - clip(a, -w, w) on the named actuator signals."""

    name: ClassVar[str] = "dead_zone"
    kind: ClassVar[str] = "actuator"
    Config: ClassVar[type] = DeadZoneConfig
    kernel: ClassVar[Any] = staticmethod(dead_zone_kernel)
    names: ClassVar[dict[str, str]] = {"width": "actuator"}

    def make_params(self) -> Sequence[float]:
        return _per(self.plant.actuator_names, self.config.width)


@dataclass(frozen=True)
class SensorBias(RegisteredPerturbation):
    """The measured state q + b."""

    name: ClassVar[str] = "sensor_bias"
    kind: ClassVar[str] = "measurement"
    Config: ClassVar[type] = SensorBiasConfig
    kernel: ClassVar[Any] = staticmethod(sensor_bias_kernel)
    names: ClassVar[dict[str, str]] = {"bias": "state"}

    def make_params(self) -> Sequence[float]:
        return _per(self.plant.state_names, self.config.bias)


@dataclass(frozen=True)
class Disturbance(RegisteredPerturbation):
    """q' + d from ``start`` on."""

    name: ClassVar[str] = "disturbance"
    kind: ClassVar[str] = "force"
    Config: ClassVar[type] = DisturbanceConfig
    kernel: ClassVar[Any] = staticmethod(disturbance_kernel)
    names: ClassVar[dict[str, str]] = {"rate": "state"}

    def make_params(self) -> Sequence[float]:
        return [*_per(self.plant.state_names, self.config.rate), float(self.config.start)]


def register() -> None:
    """Register ``dead_zone``, ``sensor_bias`` and ``disturbance``."""
    register_perturbation("dead_zone", DeadZone, "actuator dead zone: a - clip(a, -w, w) per signal (plugin example)")
    register_perturbation("sensor_bias", SensorBias, "constant bias on measured states (plugin example)")
    register_perturbation("disturbance", Disturbance, "step disturbance added to state derivatives (plugin example)")
