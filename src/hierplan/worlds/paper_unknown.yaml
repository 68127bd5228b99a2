# The paper's unknown-environment experiment (Sec. IV.D.2, Fig. 15): the robot plans on a
# 50 x 50 grid over the field and senses only a square horizon of 10 cells around itself.
# The obstacle layout is hierplan's reconstruction. SI units; 0.05 m cells. Every passage the
# robot is meant to use is at least 0.4 m wide: the TeRK cannot reverse, so it needs room to
# turn through 90 degrees on arcs; the narrower gaps (0.25-0.3 m) are dead ends it must discover.
name: paper_unknown
field: [2.5, 2.5]
robot: {radius: 0.09, wheel_radius: 0.0254, wheel_separation: 0.1397,
        max_wheel_speed: 0.1524, min_wheel_speed: 0.0}
start: [0.2, 0.2, 1.5708]
goal: [2.3, 2.3]
unknown: {grid_cells: [50, 50], sensor_horizon: 10}
obstacles:
  - [[0.55, 0.00], [0.80, 0.00], [0.80, 0.70], [0.55, 0.70]]
  - [[0.00, 1.10], [0.75, 1.10], [0.75, 1.30], [0.00, 1.30]]
  - [[1.25, 0.45], [1.50, 0.45], [1.50, 1.40], [1.25, 1.40]]
  - [[1.50, 1.15], [2.05, 1.15], [2.05, 1.35], [1.50, 1.35]]
  - [[1.65, 0.25], [2.20, 0.25], [2.20, 0.45], [1.65, 0.45]]
  - [[0.30, 1.75], [0.55, 1.75], [0.55, 2.50], [0.30, 2.50]]
  - [[0.95, 1.75], [1.50, 1.75], [1.50, 1.95], [0.95, 1.95]]
  - [[1.90, 1.75], [2.05, 1.75], [2.05, 2.00], [1.90, 2.00]]
  - [[1.80, 0.70], [2.00, 0.70], [2.00, 0.90], [1.80, 0.90]]
