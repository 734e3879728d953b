# Paper Table 1, robot is delayed (Figure 4).
# Path x_des = A sin(w r), y_des = 0, A = 1.857 pi/2 m, w = 2 pi/5 1/s; K_o as printed;
# K_sigma = 0.001, A_rt = 400 m^2/s^2; saturation T_d in [0, 16] N, u2 in [-1, 1]; 7.5 s.
# initial.mode: reference = the robot on the reference's full state at r = 0, offset in x, y
# (NOTES section 4, reading (a)); use --set initial.mode=hover for reading (b).
name: pvtol_delayed
description: "Table 1: robot is delayed (Figure 4)"
plant: {type: pvtol, m: 2.15, g: 4.98, k_s: 5.4, k_t: 4.0}
controller: {type: flat_linear, K_o: [-3604, -2328, -509.25, -39]}
path: {type: sine, amplitude: 2.9169687788581227, omega: 1.2566370614359172}
tracking: {method: ndeat, k_sigma: 0.001, a_rt: 400.0}
initial: {mode: reference, error: {x: -1.5, y: 0.0}}
perturbations:
  saturation: {enabled: true, limits: {T_d: [0.0, 16.0], u2: [-1.0, 1.0]}, anti_windup: false}
simulation: {duration: 7.5, output_dt: 0.001}
