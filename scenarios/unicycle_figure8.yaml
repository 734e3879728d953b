# Unicycle of the paper's Section 2 (kinematic model, Morin-Samson TT controller of the Springer
# Handbook of Robotics, 34.4.2) on a figure eight, from large initial position and heading errors.
# Unlike the circle, the curvature (so u2d) changes sign along the path, so the z3 u2d term of
# e_sigma = k_sigma (z1 u1d + z3 u2d (1 + z3^2) / k2) changes sign too. Claim C13. Values chosen
# before any run, the same as in unicycle_circle.yaml; never tuned to make a claim pass.
name: unicycle_figure8
description: >-
  Unicycle on a figure-eight (lemniscate) path, starting 1.5 m to the side of the reference with a
  -1 rad heading error (size 2 m, 16 s per loop); Morin-Samson controller k1 = 1 1/m, k2 = 1 1/m^2, k3 = 2 1/m;
  k_sigma = 0.5 s/m^2, a_rt = 1 m^2/s^2; 30 s.
plant: {type: unicycle}
controller:
  type: morin_samson
  # As for the circle: poles -k1 v and the roots of s^2 + k3 v s + k2 v^2 on a straight stretch,
  # k3^2 = 4 k2 (critically damped), every pole at -1 1/s at 1 m/s.
  k1: 1.0    # 1/m
  k2: 1.0    # 1/m^2
  k3: 2.0    # 1/m
  cos_min: 0.001
path:
  # Lemniscate of Gerono x = a sin(phi), y = (a/2) sin(2 phi), phi = 2 pi r / period: 4 m wide,
  # 2 m high; speed between a w = 0.79 m/s (at the tips) and a w sqrt(2) = 1.11 m/s (at the
  # crossing), w = 2 pi / period, so about the 1 m/s the gains above were chosen for; radius of
  # curvature a = 2 m at the tips, as on the circle. Never zero speed (Lemma 1 needs u1d != 0).
  type: lemniscate
  center: [0.0, 0.0]
  size: 2.0       # a, m
  period: 16.0    # s per loop of the eight
  phase: 0.0      # start at the crossing point, heading up-right (45 degrees)
tracking:
  method: tt
  k_sigma: 0.5    # s/m^2, as for the circle (a 1 m along-track lag at 1 m/s lowers sigma by 0.5)
  a_rt: 1.0       # m^2/s^2: r - t decays at k_sigma a_rt = 0.5 1/s near e = 0
initial:
  mode: reference   # the kinematic unicycle has no velocity state: hover is the same pose
  r0: 0.0
  error:
    x: 0.0      # m
    y: 1.5      # m: 1.5 m above the reference start (about 1.06 m ahead and 1.06 m to the left)
    theta: -1.0 # rad: turned 1 rad to the right
perturbations:
  saturation: {enabled: false}   # Lemma 1 assumes unclipped inputs
simulation:
  duration: 30.0
metrics:
  tolerance: 0.05   # m
