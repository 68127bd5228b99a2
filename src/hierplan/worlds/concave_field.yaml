# Non-convex obstacles: a U-shaped trap open toward the start and lying across the straight
# line to the goal (a robot that heads straight at the goal drives into the U), an L-shaped
# wall below it and a convex block above. The paper's 12 ft x 8 ft field and robot; SI units.
name: concave_field
field: [3.6576, 2.4384]
robot: {radius: 0.09, wheel_radius: 0.0254, wheel_separation: 0.1397,
        max_wheel_speed: 0.1524, min_wheel_speed: 0.0}
start: [0.3, 1.2, 0.0]
goal: [3.3, 1.2]
obstacles:
  # U: arms along x (y 0.75-0.9 and 1.5-1.65), back wall at x 1.95-2.1; open toward -x.
  - [[1.5, 0.75], [2.1, 0.75], [2.1, 1.65], [1.5, 1.65], [1.5, 1.5], [1.95, 1.5],
     [1.95, 0.9], [1.5, 0.9]]
  # L: a foot along x and a leg up along y, in the lower right.
  - [[2.45, 0.25], [3.1, 0.25], [3.1, 0.4], [2.6, 0.4], [2.6, 0.85], [2.45, 0.85]]
  - [[0.8, 1.85], [1.1, 1.8], [1.15, 2.1], [0.85, 2.15]]
