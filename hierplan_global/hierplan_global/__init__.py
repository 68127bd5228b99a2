"""hierplan global planner nodes: known-map triangulation planner and unknown-map incremental grid planner."""
