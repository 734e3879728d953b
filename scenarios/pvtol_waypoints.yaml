# A waypoint mission for the PVTOL: six waypoints (a zig-zag out and a turn back), joined by
# the smooth C4 reference of path type `waypoints` (degree-9 spline, each leg its length / 1.4
# m/s, the first and last legs longer to start from and stop at rest: 12.1 s), then a hover at
# the last waypoint. Its nominal thrust command peaks at about 14.3 N, inside [0, 16] N; at
# 1.9 m/s eatrun would refuse the scenario (path.speed). The robot starts hovering 0.5 m behind
# and 0.3 m below the first waypoint.
name: pvtol_waypoints
description: "waypoint mission: 6 waypoints at 1.4 m/s cruise, smooth C4 reference, 14 s"
plant: {type: pvtol}
controller: {type: flat_linear}
path:
  type: waypoints
  points: [[0.0, 0.0], [2.5, 1.0], [4.5, 0.0], [6.0, 1.5], [4.5, 3.0], [2.0, 2.5]]
  speed: 1.4
tracking: {method: ndeat}
initial: {mode: hover, error: {x: -0.5, y: -0.3}}
simulation: {duration: 14.0}
