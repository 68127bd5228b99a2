# Obstacles seen or known, as convex polygons in header.frame_id (normally "map"), metres.
# Polygon ids are stable across messages: the same physical obstacle keeps its id.
std_msgs/Header header
ConvexPolygon[] obstacles
