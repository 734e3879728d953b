# Paper Test 2 (Figure 8): the path of points equidistant (1.5 m) from the origin, where the
# projection of the path follower of [26] is undefined. The robot starts at the origin
# (hovering at rest there), the reference at (-1.5, 0). The paper gives no speed: 1.5 m/s
# (1 rad/s): on this vertical circle the nominal thrust varies between m (g - v^2/R) = 7.5 N at
# the top and m (g + v^2/R) = 13.9 N at the bottom, inside [0, 16] N.
name: pvtol_equidistant
description: "Test 2: circle of radius 1.5 m about the robot's start (Figure 8)"
plant: {type: pvtol}
controller: {type: flat_linear}
path: {type: circle, center: [0.0, 0.0], radius: 1.5, speed: 1.5, start_angle: 3.141592653589793}
tracking: {method: ndeat, k_sigma: 0.001, a_rt: 400.0}
initial: {mode: hover, error: {x: 1.5, y: 0.0}}
simulation: {duration: 7.5}
