# The plugin's plant: run with
#   eatrun --plugin examples/plugins/eatrun_double_integrator.py simulate examples/plugins/double_integrator.yaml
name: double_integrator_circle
plant:
  type: double_integrator
controller:
  type: lqr
tracking:
  method: ndeat
  k_sigma: 0.5
  a_rt: 1.0
initial:
  error: {x: -1.0, y: 0.5}
simulation:
  duration: 10.0
  output_dt: 0.01
