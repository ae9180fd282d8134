# A 0.5 m wire near a UR5: one end in a fixed gripper, the other in the arm's gripper.
# The rod is the paper's (c = 1 N m^2, e.g. a steel wire of 3.2 mm diameter) at length 0.5 m,
# so the chart and the sampling box are the paper's scaled by the length (moments / L, forces
# / L^2); the start is the Figure 1 start scaled the same way. Positions in metres.
rod:
  stiffness: [1.0, 1.0, 1.0]
  radius: 0.005
  length: 0.5
sampling:
  moment_max: 12.566370614359172
  force_max: 400
start: [-5.852912459092271, 2.8154489206003794, 7.7989436055241255, 11.384954746258833, -14.634370925565337, 35.76682167768313]
goal: [-4.2063903135957394, 6.985502398371089, 7.284804953747988, 31.88190680450412, -24.61229102786454, 41.039472729078426]
planner:
  name: PRM
  time_limit: 20
base_pose:                     # the fixed gripper, 0.5 m in front of the arm, 0.5 m up
  position: [0.4, 0.3, 0.5]
obstacles:
  - {type: box, size: [1.0, 1.0, 0.1], position: [0.25, 0.2, -0.055]}   # the table, top at z = -5 mm
execution: {max_speed: 0.05, max_angular_speed: 0.5, max_acceleration: 0.2, max_angular_acceleration: 2.0}
robot:
  model: ur5
  base_pose: {position: [0, 0, 0]}
  tool_link: tool0
  tool_offset:                 # the gripper 5 cm beyond the flange; the rod enters it along -z of tool0
    position: [0, 0, 0.05]
    quaternion: [0, 0.7071067811865476, 0, 0.7071067811865476]
seed: 1
