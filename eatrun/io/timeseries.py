"""The run's time series as ordered named columns (the ``timeseries.csv`` contract).

Columns: ``t, r, sigma, V``, the plant's states, the demanded inputs, the applied inputs
(``<input>_applied``) and any other applied actuator signal (PVTOL: ``T_d_applied``, the thrust
command reaching the motor after sigma_1), then the reference position at r (``x_des``,
``y_des``) and the position error (``e_x``, ``e_y``).
"""

from __future__ import annotations

import numpy as np

from eatrun.analysis.metrics import position_error
from eatrun.engine.simulate import SimulationResult


def columns(res: SimulationResult) -> dict[str, np.ndarray]:
    plant = res.loop.plant
    s = res.signals
    n = res.t.shape

    def full(v: object) -> np.ndarray:
        return np.array(np.broadcast_to(np.asarray(v, dtype=float), n))

    cols: dict[str, np.ndarray] = {"t": res.t.copy(), "r": res.y[-1].copy(), "sigma": full(s.sigma), "V": full(s.V)}
    for i, name in enumerate(plant.state_names):
        cols[name] = res.y[i].copy()
    for name, u in zip(plant.input_names, s.u):
        cols[name] = full(u)
    act = plant.actuator_names
    for name in plant.input_names:
        cols[f"{name}_applied"] = full(s.a[act.index(name)])
    for i, name in enumerate(act):
        if name not in plant.input_names:
            cols[f"{name}_applied"] = full(s.a[i])
    for k, name in enumerate(plant.position_names):
        cols[f"{name}_des"] = full(s.ref[k][0])
    cols.update(position_error(res))
    return cols
