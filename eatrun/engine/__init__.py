"""Solvers: a closed loop in, a result out, no I/O.

- :mod:`~eatrun.engine.simulate`: one run on scipy (LSODA through ``odeint``, or a stepped
  ``OdeSolver``), returning a :class:`~eatrun.engine.simulate.SimulationResult` with its status;
- :mod:`~eatrun.engine.compiled`: the numba kernels (LSODA right-hand side, batch DP5/RK4).
"""
