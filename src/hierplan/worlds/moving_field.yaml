# Moving obstacles: the paper's 12 ft x 8 ft field and robot with three of its standing
# obstacles, and four that move or appear (issue 15). SI units: m, s, m/s.
# An obstacle written as a mapping has its outline where it is when it appears (appear_at,
# default 0 s) and a motion translating it from there (it never turns). The planners still
# treat every obstacle as static: with ground truth they are given the field at t = 0.
name: moving_field
field: [3.6576, 2.4384]
robot: {radius: 0.09, wheel_radius: 0.0254, wheel_separation: 0.1397,
        max_wheel_speed: 0.1524, min_wheel_speed: 0.0}
start: [0.25, 0.25, 0.0]
goal: [3.4, 2.19]
obstacles:
  - [[0.9, 1.16], [0.79, 1.22], [0.72, 1.44], [0.96, 1.58]]
  - [[1.25, 0.35], [1.75, 0.30], [1.80, 0.75], [1.35, 0.85]]
  - [[2.55, 1.55], [3.05, 1.40], [3.20, 1.75], [2.75, 2.00]]
  # A cart shuttling along y = 0.7 between x = 0.4 and 1.05 (its centre follows the path).
  - outline: [[0.32, 0.62], [0.48, 0.62], [0.48, 0.78], [0.32, 0.78]]
    motion: {patrol: {path: [[0.4, 0.7], [1.05, 0.7]], speed: 0.05}}
  # A block crossing the field along x 1.95-2.2 at 6 cm/s, bouncing off the long edges.
  - outline: [[1.95, 0.1], [2.2, 0.1], [2.2, 0.3], [1.95, 0.3]]
    motion: {velocity: [0.0, 0.06]}
  # A box pushed from y 0.3 to y 1.1 between t = 10 s and 40 s, then left there.
  - outline: [[3.1, 0.2], [3.3, 0.2], [3.3, 0.4], [3.1, 0.4]]
    motion: {waypoints: [[10.0, 3.2, 0.3], [40.0, 3.2, 1.1]]}
  # Something dropped into the field at t = 15 s; it stays where it falls.
  - outline: [[0.3, 1.8], [0.55, 1.85], [0.4, 2.05]]
    appear_at: 15.0
