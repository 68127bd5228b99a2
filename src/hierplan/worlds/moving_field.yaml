# Moving obstacles: the paper's 12 ft x 8 ft field and robot with three of its standing
# obstacles, and four that move or appear (issue 15), all off the robot's straight route to the
# goal, so the planners, which still treat every obstacle as static (with ground truth they are
# given the field at t = 0), get there. An obstacle written as a mapping has its outline where it
# is when it appears (appear_at, default 0 s) and a motion translating it from there (it never
# turns). SI units: m, s, m/s.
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
  # A cart driving round a 0.5 m square loop in the lower right (its centre follows the path).
  - outline: [[2.32, 0.42], [2.48, 0.42], [2.48, 0.58], [2.32, 0.58]]
    motion: {patrol: {path: [[2.4, 0.5], [2.9, 0.5], [2.9, 1.0], [2.4, 1.0]], speed: 0.05}}
  # A low block running along the bottom edge at 8 cm/s, bouncing off the side edges.
  - outline: [[1.0, 0.0], [1.3, 0.0], [1.3, 0.1], [1.0, 0.1]]
    motion: {velocity: [0.08, 0.0]}
  # A box pushed from y 0.3 to y 1.1 between t = 10 s and 40 s, then left there.
  - outline: [[3.1, 0.2], [3.3, 0.2], [3.3, 0.4], [3.1, 0.4]]
    motion: {waypoints: [[10.0, 3.2, 0.3], [40.0, 3.2, 1.1]]}
  # Something dropped into the field at t = 15 s; it stays where it falls.
  - outline: [[0.3, 1.8], [0.55, 1.85], [0.4, 2.05]]
    appear_at: 15.0
