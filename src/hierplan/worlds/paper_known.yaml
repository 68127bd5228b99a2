# The paper's known-environment experiment (Sec. IV.D.1, Fig. 14): a 12 ft x 8 ft field with six
# convex obstacles, start near the lower-left corner, goal near the upper-right. SI units.
# The obstacle coordinates are hierplan's reconstruction of the layout in the paper's figures.
name: paper_known
field: [3.6576, 2.4384]
robot: {radius: 0.09, wheel_radius: 0.0254, wheel_separation: 0.1397,
        max_wheel_speed: 0.1524, min_wheel_speed: 0.0}
start: [0.25, 0.25, 0.0]
goal: [3.4, 2.19]
obstacles:
  - [[0.9, 1.16], [0.79, 1.22], [0.72, 1.44], [0.96, 1.58]]
  - [[1.25, 0.35], [1.75, 0.30], [1.80, 0.75], [1.35, 0.85]]
  - [[1.55, 1.30], [1.95, 1.10], [2.20, 1.45], [1.80, 1.80]]
  - [[2.35, 0.45], [2.80, 0.55], [2.70, 0.95], [2.30, 0.90]]
  - [[2.55, 1.55], [3.05, 1.40], [3.20, 1.75], [2.75, 2.00]]
  - [[1.05, 1.95], [1.50, 1.90], [1.45, 2.25], [1.10, 2.30]]
