# The paper's unknown-environment experiment (Sec. IV.D.2, Fig. 15): the robot plans on a
# 50 x 50 grid over the field and senses only a square horizon of 10 cells around itself.
# The obstacle layout is hierplan's reconstruction. SI units; 0.05 m cells.
name: paper_unknown
field: [2.5, 2.5]
robot: {radius: 0.09, wheel_radius: 0.0254, wheel_separation: 0.1397,
        max_wheel_speed: 0.1524, min_wheel_speed: 0.0}
start: [0.2, 0.2, 0.0]
goal: [2.3, 2.3]
unknown: {grid_cells: [50, 50], sensor_horizon: 10}
obstacles:
  - [[0.45, 0.05], [0.70, 0.05], [0.70, 0.75], [0.45, 0.75]]
  - [[0.05, 1.05], [0.80, 1.05], [0.80, 1.25], [0.05, 1.25]]
  - [[1.05, 0.40], [1.30, 0.40], [1.30, 1.40], [1.05, 1.40]]
  - [[1.30, 1.15], [1.95, 1.15], [1.95, 1.35], [1.30, 1.35]]
  - [[1.60, 0.25], [2.20, 0.25], [2.20, 0.45], [1.60, 0.45]]
  - [[0.35, 1.60], [0.60, 1.60], [0.60, 2.45], [0.35, 2.45]]
  - [[0.95, 1.75], [1.55, 1.75], [1.55, 1.95], [0.95, 1.95]]
  - [[1.85, 1.65], [2.05, 1.65], [2.05, 2.20], [1.85, 2.20]]
  - [[1.60, 0.70], [1.85, 0.70], [1.85, 0.95], [1.60, 0.95]]
