# Obstacles seen or known, as convex polygons in header.frame_id (normally "map"), metres.
# Polygon ids are stable across messages: the same physical obstacle keeps its id. A non-convex
# obstacle is carried as several convex pieces that share that obstacle's id; their union is the
# obstacle.
std_msgs/Header header
ConvexPolygon[] obstacles
# Outline bound, metres, >= 0: each real obstacle lies inside its published polygons grown by
# this distance (pixel footprint back-projected through the calibration plus localisation
# uncertainty). Consumers grow the obstacles by it; 0 for a map that is exact (a world file).
float64 outline_bound 0.0
