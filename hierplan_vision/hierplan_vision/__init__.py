"""hierplan overhead-camera nodes: simulated camera and localiser for the robot and the obstacles."""
