# Paper Section 1, model deviation: the real system is x' = (1 + delta) u with delta = 0.2.
# Steady errors (NOTES section 2): TT delta u_des / ((1 + delta) K_p) = 0.3333 m,
# NDEAT delta u_des / ((1 + delta) K_p + K_r) = 0.1818 m. 40 s is ample (time constants <= 2 s).
name: integrator_delta
description: One-state system with a 20 % input-scale deviation (steady-state errors)
plant: {type: integrator}
controller: {type: proportional, k_p: 0.5}
path: {type: line, velocity: [1.0, 0.0]}
tracking: {method: ndeat, form: section1, k_sigma: 0.5, a_rt: 2.0}
initial: {error: {x: -1.5}}
perturbations: {delta: 0.2}
simulation: {duration: 40.0}
