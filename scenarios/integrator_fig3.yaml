# Paper Section 1 / Figure 3: the one-state system x' = u, u_des = 1 m/s, e(0) = -1.5 m,
# K_p = K_r = 0.5 1/s, 10 s, with the Section 1 rate laws (tracking.form: section1):
#   NDEAT r' = 1 + K_r e / u_des;  SDEAT r' = 1 + K_rt e_rt / (A_rt + u_des), A_rt = 2.0.
# The paper gives no K_rt; K_rt = K_r = 0.5 here (tracking.k_sigma).
name: integrator_fig3
description: Paper Figure 3, one-state TT / NDEAT / SDEAT with a -1.5 m initial error
plant: {type: integrator}
controller: {type: proportional, k_p: 0.5}
path: {type: line, start: [0.0, 0.0], velocity: [1.0, 0.0]}
tracking: {method: ndeat, form: section1, k_sigma: 0.5, a_rt: 2.0}
initial: {error: {x: -1.5}}
simulation: {duration: 10.0}
