# The paper's Fig. 8: 6 distinct stable, self-collision-free equilibria with one gripper pose,
# each consecutive pair joined by one straight line in A (valid at the planner's resolution 0.5 and at 0.05); visited in order (start, via, goal).
# max |tip(x) - tip(start)| = 6.5e-11; chart distances between consecutive ones: 41.07, 24.76, 37.93, 35.98, 42.93
# found by scripts/find_figure8.py --seed 1 --box-scale 1.5 --poses 400 --stop --write configs/figure8.yaml (pose 76 of 76 tried, map sample 1339)
# the sampling box is the paper's times 1.5 (|m| <= 3 pi, |f| <= 150): three of the six have a moment above 2 pi (up to 9.15); in the paper's box, 1,212 poses tried (scripts/find_figure8.py --seed 0, and --seed 2 --climb-from 4 --climb 8) held at most 4 valid equilibria
rod:
  stiffness: [1.0, 1.0, 1.0]
  radius: 0.01
  length: 1.0
sampling:
  moment_max: 9.42477796076938
  force_max: 150.0
start: [6.032370051008393, -4.87780262973221, 1.54981041638253, 20.044055193678872, -0.781098609513292, -14.100533190833682]
goal:  [-6.752515961776526, 1.0393379398229308, 2.969967075967395, 25.298426150007074, -4.7464043509218214, 17.518647382837543]
via:
  - [-2.87913452523224, -1.7860181379927624, 1.1069758997531811, -5.9051816016963885, 13.190716255292285, 12.894568653996421]
  - [3.034020825842682, 2.0163497190544217, 1.444784986846969, -7.452792076317152, 16.337148756601405, -10.584013062106518]
  - [6.181783261281128, -2.7802508307194405, -9.1535563205737, -12.65581235406812, -18.82150941361286, -16.073249765015053]
  - [-6.669795308606195, 2.5918516339333935, -8.826590844886972, -11.649639564655516, -23.075170756786562, 16.81324410763306]
planner:
  name: PRM
  params: {}
  time_limit: 10
local_connection: A
seed: 1
