"""Perturbations: wrappers between the controller's demand and the plant's actuators.

A plant exposes named actuator signals (``Plant.actuator_names``; PVTOL: ``u1`` the rate of
the thrust-command integrator, ``T_d`` the thrust command reaching the motor in N, ``u2`` the
stabilator). Wrappers transform the tuple of these signals, in the order given in the
scenario's ``perturbations`` section (delta first, then saturation):

- :class:`InputScale` (``delta``): applied = (1 + delta) x demanded. A number applies to every
  *input* channel (``Plant.input_names``: the integrator's u, the PVTOL's u1 and u2); a mapping
  gives a delta per actuator signal (e.g. ``{T_d: 0.1}``: the motor receives 1.1 T_d).
- :class:`Saturation`: clip each named signal to [lo, hi] (the paper's sigma_1, sigma_2).
  With ``anti_windup: true`` an integrating input stops pushing its clipped signal further out
  (PVTOL: u1 is zeroed while T_d > hi and u1 > 0, or T_d < lo and u1 < 0).

The controller never sees these: it computes z from the measured state with its nominal model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .models.base import Plant


@dataclass(frozen=True)
class InputScale:
    """Multiply actuator signal i by gains[i] = 1 + delta_i."""

    gains: tuple[float, ...]

    def apply(self, a: tuple[Any, ...], q: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        return tuple(ai * gi if gi != 1.0 else ai for ai, gi in zip(a, self.gains))


@dataclass(frozen=True)
class Saturation:
    """Clip signals ``index -> (lo, hi)``; optional anti-windup ``clipped index -> input index``."""

    limits: tuple[tuple[int, float, float], ...]
    anti_windup: tuple[tuple[int, int, float, float], ...] = ()

    def apply(self, a: tuple[Any, ...], q: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        out = list(a)
        if xp.is_array:
            for sig, inp, lo, hi in self.anti_windup:
                s, u = a[sig], a[inp]
                out[inp] = xp.where(((s >= hi) & (u > 0)) | ((s <= lo) & (u < 0)), 0.0 * u, u)
            for i, lo, hi in self.limits:
                out[i] = xp.minimum(xp.maximum(out[i], lo), hi)
            return tuple(out)
        # Scalar path (inside the solver): plain comparisons, no function calls.
        for sig, inp, lo, hi in self.anti_windup:
            s, u = a[sig], a[inp]
            if (s >= hi and u > 0) or (s <= lo and u < 0):
                out[inp] = 0.0
        for i, lo, hi in self.limits:
            v = out[i]
            if v < lo:
                out[i] = lo
            elif v > hi:
                out[i] = hi
        return tuple(out)


def build_wrappers(plant: Plant, delta: float | dict[str, float], limits: dict[str, tuple[float, float]],
                   saturation_enabled: bool, anti_windup: bool) -> tuple[list[Any], list[Any]]:
    """The wrapper chain for a scenario, split as (before saturation, saturation).

    The split lets post-processing tell the demanded-and-scaled signal from the clipped one.
    """
    names = plant.actuator_names
    index = {n: i for i, n in enumerate(names)}
    pre: list[Any] = []
    if isinstance(delta, dict):
        gains = [1.0] * len(names)
        for n, d in delta.items():
            gains[index[n]] = 1.0 + d
    else:
        gains = [1.0 + delta if n in plant.input_names else 1.0 for n in names]
    if any(g != 1.0 for g in gains):
        pre.append(InputScale(tuple(gains)))
    sat: list[Any] = []
    if saturation_enabled and limits:
        lim = tuple((index[n], float(lo), float(hi)) for n, (lo, hi) in limits.items())
        aw = ()
        if anti_windup:
            aw = tuple((index[s], index[u], float(limits[s][0]), float(limits[s][1]))
                       for s, u in plant.windup.items() if s in limits)
        sat.append(Saturation(lim, aw))
    return pre, sat
