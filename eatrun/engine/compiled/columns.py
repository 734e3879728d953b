"""Columns of the batch engine's metrics array M (one row per run) and the reasons a run ends."""

from __future__ import annotations

M_STATUS, M_T_EVENT, M_T_END, M_IAE, M_ISE, M_MAX_ERR, M_FINAL_ERR, M_CONV = 0, 1, 2, 3, 4, 5, 6, 7
M_V0, M_VF, M_T1PCT, M_FINAL_R, M_FINAL_RMT, M_SIG_MIN, M_SIG_MAX, M_CLIP_ANY = 8, 9, 10, 11, 12, 13, 14, 15
M_CLIP = 16          # MAX_ACT columns: clipped-sample count per actuator signal
M_PEAK_U = 20        # 2 columns: max |u| per demanded input
M_MIN_Y, M_MAX_TD, M_MIN_TD, M_N_SAMPLES, M_REASON = 22, 23, 24, 25, 26
M_NFEV = 27          # right-hand-side evaluations
M_N_STEPS = 28       # steps taken (DP5: accepted; RK4: fixed steps)
M_N_REJECTED = 29    # DP5: rejected steps
M_LAST_ABOVE = 30    # internal: index of the last sample with error >= tolerance (-1: none)
M_PATH_IAE, M_PATH_ISE, M_PATH_MAX, M_PATH_FINAL = 31, 32, 33, 34     # path error (eatrun.analysis.metrics)
M_SCHED_IAE, M_SCHED_ISE, M_SCHED_MAX, M_SCHED_FINAL = 35, 36, 37, 38  # schedule error
M_MAX_RMT, M_T_COMPLETE, M_T_START, M_R0, M_SETTLED = 39, 40, 41, 42, 43
M_WIN_N, M_WIN_T0, M_WIN_TL = 44, 45, 46   # samples in metrics.window, first and last time
M_WIN_ISE_E, M_WIN_MAX_E, M_WIN_ISE_P, M_WIN_MAX_P, M_WIN_ISE_S, M_WIN_MAX_S = 47, 48, 49, 50, 51, 52
N_M = 53
REASON_NONFINITE, REASON_BOUND, REASON_SINGULAR, REASON_STEP_SMALL, REASON_MAX_STEPS = 1, 2, 3, 4, 5
