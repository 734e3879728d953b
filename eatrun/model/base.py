"""Interfaces shared by every plant and controller.

A *plant* is a right-hand side: ``rhs(q, a, xp) -> dq/dt`` where ``a`` are the applied
actuator signals (after perturbation wrappers). ``actuators(q, u)`` says which signals the
wrappers may act on, given the state and the demanded input. For the integrator that is just
``u``; for the PVTOL it is ``(u1, T_d, u2)``: the thrust-command integrator rate, the thrust
command that reaches the motor (the paper's sigma_1(T_d)), and the stabilator (sigma_2(u2)).

A *controller* provides ``evaluate(q, r, t, ref, xp)`` -> :class:`ControlOutput`: the demanded
input u(q, r), its Lyapunov function V, and the term
    g = < dV/de |_(e = e^r), (dh_e/dq_des) f_q(q_des, u_des, r) >
that every tracking rate law (TT, NDEAT, SDEAT) needs. Rate laws never look inside a
controller, so they work with every controller unchanged (paper, Section 2).

All functions take an array namespace ``xp`` (:mod:`eatrun.util.xp`): state components are either
Python floats (inside the solver) or numpy arrays (over output samples or sweep runs).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol


class ControlOutput(NamedTuple):
    """What a controller returns at one instant (elements are floats or arrays)."""

    u: tuple[Any, ...]
    """Demanded inputs, in the plant's ``input_names`` order."""
    V: Any
    """Lyapunov function of the controller's error (for SDEAT the V part of V2)."""
    g: Any
    """<dV/de, dh_e/dq_des f_des>: the factor that multiplies e_sigma in dV/dt."""
    singular: Any
    """True where the input map is singular (e.g. PVTOL thrust near 0)."""
    dxc: tuple[Any, ...] = ()
    """d/dt of the controller's own states (a dynamic controller's, e.g. the quadrotor
    ``flat_dynamic``'s thrust and its rate; its class names them in ``state_names``), or ()."""


class Plant(Protocol):
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    position_names: tuple[str, ...]
    windup: dict[str, str]
    """Clipped actuator signal -> the input that integrates it (for anti-windup)."""
    path_order: int
    """How many r-derivatives of the path the controller needs."""

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]: ...

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any) -> tuple[Any, ...]: ...


class Controller(Protocol):
    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any) -> ControlOutput: ...

    def singular_reason(self, q: tuple[float, ...], ref: Any = None) -> str | None:
        """Why u(q, r) is undefined at the state q and the path's flat output ``ref`` at r (the
        run then ends ``diverged``), or None."""
        ...


@dataclass(frozen=True)
class PlantSpec:
    """What a plant module registers (its ``SPEC``, named by :data:`eatrun.model.plants.PLANTS`)."""

    plant: type
    controllers: dict[str, type]
    """``controller.type`` -> controller class."""
    defaults: dict[str, Any]
    """The scenario values that differ from the generic ones."""
    section1_methods: dict[str, type] = field(default_factory=dict)
    initial_error_keys: tuple[str, ...] = field(kw_only=True)
    """The ``initial.error`` keys the plant accepts (x, y in m; theta in rad)."""
