"""Columns of the batch engine's metrics array M (one row per run) and the reasons a run ends."""

from __future__ import annotations

M_STATUS, M_T_EVENT, M_T_END, M_IAE, M_ISE, M_MAX_ERR, M_FINAL_ERR, M_CONV = 0, 1, 2, 3, 4, 5, 6, 7
M_V0, M_VF, M_T1PCT, M_FINAL_R, M_FINAL_RMT, M_SIG_MIN, M_SIG_MAX, M_CLIP_ANY = 8, 9, 10, 11, 12, 13, 14, 15
M_CLIP = 16          # 8 columns (MAX_ACT): clipped-sample count per actuator signal
M_PEAK_U = 24        # 8 columns (MAX_IN): max |u| per demanded input
M_MIN_Y, M_MAX_TD, M_MIN_TD, M_N_SAMPLES, M_REASON = 32, 33, 34, 35, 36
M_NFEV = 37          # right-hand-side evaluations
M_N_STEPS = 38       # steps taken (DP5: accepted; RK4: fixed steps)
M_N_REJECTED = 39    # DP5: rejected steps
M_LAST_ABOVE = 40    # internal: index of the last sample with error >= tolerance (-1: none)
M_PATH_IAE, M_PATH_ISE, M_PATH_MAX, M_PATH_FINAL = 41, 42, 43, 44     # path error (eatrun.analysis.metrics)
M_SCHED_IAE, M_SCHED_ISE, M_SCHED_MAX, M_SCHED_FINAL = 45, 46, 47, 48  # schedule error
M_MAX_RMT, M_T_COMPLETE, M_T_START, M_R0, M_SETTLED = 49, 50, 51, 52, 53
M_WIN_N, M_WIN_T0, M_WIN_TL = 54, 55, 56   # samples in metrics.window, first and last time
M_WIN_ISE_E, M_WIN_MAX_E, M_WIN_ISE_P, M_WIN_MAX_P, M_WIN_ISE_S, M_WIN_MAX_S = 57, 58, 59, 60, 61, 62
M_N_HOLDS = 63      # DP5 on a path whose velocity jumps: times r was held (sliding at a jump)
N_M = 64
REASON_NONFINITE, REASON_BOUND, REASON_SINGULAR, REASON_STEP_SMALL, REASON_MAX_STEPS, REASON_HISTORY = 1, 2, 3, 4, 5, 6
"""Why a run ended early (M_REASON; 0: it did not): a non-finite state, a state beyond the
divergence bound, a singular controller, a step below 10 ulp of t, the step budget, a delay's
read of a step the state history no longer holds (eatrun.engine.compiled.history)."""
