# The paper's Fig. 3 (planar rod, section 3): both grippers begin and end in the same pose
# (tip at (0.8, 0) facing the base), and the rod moves between two different stable
# equilibria, buckled to one side and to the other. Written by scripts/make_figure3.py.
rod: {planar: true, stiffness: 1.0, radius: 0.01, length: 1.0}
sampling: {moment_max: 6.283185307, force_max: 100}
start: [5.8495764470, -43.9291638689, 0.0]
goal: [-5.8495764470, -43.9291638688, 0.0]
planner: {name: RRTConnect, time_limit: 20.0}
seed: 1
