# A steel wire 1 mm thick and 0.5 m long, with its weight (rod.density): E I = 9.8e-3 N m^2,
# w = 0.0605 N/m, so w L^3 / (E I) = 0.77. SI units throughout (m, N).
# The base gripper is horizontal (body x along world x) and gravity points down (-z).
# Start: the base carries the wire's own weight (a_w = (0, w L^2 / 2, 0, 0, 0, -w L),
# Rod.weight_wrench: a nearly straight cantilever); goal: a bent, twisted state.
rod:
  material: {young_modulus: 2.0e+11, shear_modulus: 7.9e+10}
  radius: 0.0005
  length: 0.5
  density: 7850
gravity: [0.0, 0.0, -1.0]
start: [0.0, 0.0075577, 0.0, 0.0, 0.0, -0.0302308]
goal: [-0.0013886, 0.0364491, 0.0100918, 0.863036, -0.998187, -0.313146]
planner:
  name: PRM
  time_limit: 10
seed: 1
