"""hierplan mid-level planner node: receding-horizon B-spline trajectories inside convex feasible sets."""
