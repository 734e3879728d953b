# Unicycle of the paper's Section 2 (kinematic model, Morin-Samson TT controller of the Springer
# Handbook of Robotics, 34.4.2) on a circle, from large initial position and heading errors.
# Claim C13: under NDEAT (e_sigma = k_sigma (z1 u1d + z3 u2d (1 + z3^2) / k2)) the same controller
# stays convergent and converges at least as fast as under TT. Values chosen before any run; never
# tuned to make a claim pass.
name: unicycle_circle
description: >-
  Unicycle on a circle of radius 2 m at 1 m/s, starting 1.5 m behind the reference with a 1 rad
  heading error; Morin-Samson controller k1 = 1 1/m, k2 = 1 1/m^2, k3 = 2 1/m; k_sigma = 0.5 s/m^2,
  a_rt = 1 m^2/s^2; 20 s.
plant: {type: unicycle}
controller:
  type: morin_samson
  # On a straight path at speed v the linearised errors have poles -k1 v (z1) and the roots of
  # s^2 + k3 v s + k2 v^2 (z2, z3): k3^2 = 4 k2 is critically damped, every pole at -1 1/s at
  # v = 1 m/s, a transient of a few seconds, short against the 12.6 s lap.
  k1: 1.0    # 1/m
  k2: 1.0    # 1/m^2 (also the weight 1/k2 of z3^2 in V)
  k3: 2.0    # 1/m
  cos_min: 0.001   # |cos(theta - theta_des)| below this ends the run (singular z3)
path:
  type: circle
  center: [0.0, 0.0]
  radius: 2.0     # m; curvature 0.5 1/m, u2d = 0.5 rad/s
  speed: 1.0      # m/s: u1d = 1 m/s
  start_angle: -1.5707963267948966   # -pi/2: start at (0, -2), heading +x
  direction: ccw
tracking:
  method: tt
  # sigma = 1 - k_sigma g with g in m^2/s: a 1 m along-track lag at 1 m/s lowers sigma by 0.5,
  # the scale of the paper's Section 1 K_r = 0.5 (the integrator's sigma = 1 + k_sigma e u_des).
  k_sigma: 0.5    # s/m^2
  # SDEAT, V2 = V + a_rt (r - t)^2 / 2: a 1 s lag at 1 m/s weighs like 1 m of position error, and
  # near e = 0 r - t decays at k_sigma a_rt = 0.5 1/s (the paper's PVTOL: 0.001 x 400 = 0.4 1/s).
  a_rt: 1.0       # m^2/s^2
initial:
  mode: reference   # the kinematic unicycle has no velocity state: hover is the same pose
  r0: 0.0
  error:
    x: -1.5     # m: the robot 1.5 m behind the reference start, along the tangent
    y: 0.0      # m
    theta: 1.0  # rad: turned 1 rad to the left (towards the centre)
perturbations:
  saturation: {enabled: false}   # Lemma 1 assumes unclipped inputs
simulation:
  duration: 20.0
metrics:
  tolerance: 0.05   # m, as for the PVTOL
