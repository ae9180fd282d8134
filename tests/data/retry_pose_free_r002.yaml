# class c1,1,1-pose-free-r0.02-A, problem 6, made by scripts/make_planning_classes.py --seed 0
rod:
  stiffness: [1.0, 1.0, 1.0]
  radius: 0.02
  length: 1.0
sampling: {moment_max: 6.283185307179586, force_max: 100.0}
planner:
  name: PRM
  params: {}
  time_limit: 10.0
local_connection: A
start: [3.8335445334412306, -1.206472449350633, -5.616128788211648, 10.504937481179823,
  -42.44063227162103, -11.389053350799983]
goal: [-0.1763804371131345, -0.7710497415287947, 2.6997678930561855, 8.05011388879139,
  22.7591688598794, -8.663837488045434]
seed: 6
