# The global planner's corridor: convex, obstacle-free sets ordered from the start's set to the
# goal's, consecutive sets overlapping with positive area, plus the waypoints (start to goal).
# Frame: header.frame_id (normally "map"), metres.

uint8 STATUS_OK=0
uint8 STATUS_UNREACHABLE=1
uint8 STATUS_INVALID_INPUT=2
uint8 STATUS_NO_PLAN=3

std_msgs/Header header
# Increments whenever a new plan replaces the previous one.
uint32 plan_id
# "known/funnel", "known/centroid", "unknown/dstar-lite", ...
string planner
ConvexPolygon[] sets
geometry_msgs/Point[] waypoints
uint8 status
