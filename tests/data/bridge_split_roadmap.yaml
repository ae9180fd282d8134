# problem 18 of the class c1,2,0.6-far-free-r0.02-A (scripts/make_planning_classes.py --seed 0 --problems 20): LazyPRM's roadmap splits in two there without the component bridges (tests/test_bridge.py)
rod:
  stiffness: [1.0, 2.0, 0.6]
  radius: 0.02
  length: 1.0
sampling: {moment_max: 6.283185307179586, force_max: 100.0}
planner:
  name: LazyPRM
  params: {}
  time_limit: 10.0
local_connection: A
start: [-3.2845099679874292, 3.0503139400505273, 2.1121759209273296, -15.814492721713847,
  -27.579060549093555, -9.029947494654508]
goal: [5.382813203206027, -3.395227677427355, 4.759420598374913, 47.12551791370586,
  8.392981247450535, 35.024300828645096]
seed: 18
