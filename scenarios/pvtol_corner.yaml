# Claim C12, curvature discontinuities: the PVTOL flies a 3 m x 2 m rectangle of straight lines
# at constant speed with no smoothing at the corners (path.type: corner), so the reference
# velocity turns by 90 degrees instantly four times. The robot starts on the reference
# (reference mode, no initial error): every error comes from the corners. The paper names the
# perturbation but gives no path; this one is ours. Controller and tracking values as Table 1.
name: pvtol_corner
description: "C12: rectangle with sharp corners, 1 m/s, starting on the reference"
plant: {type: pvtol}
controller: {type: flat_linear}
path: {type: corner, points: [[-1.5, 0.0], [1.5, 0.0], [1.5, 2.0], [-1.5, 2.0], [-1.5, 0.0]], speed: 1.0}
tracking: {method: ndeat, k_sigma: 0.001, a_rt: 400.0}
initial: {mode: reference, error: {x: 0.0, y: 0.0}}
simulation: {duration: 12.0}
