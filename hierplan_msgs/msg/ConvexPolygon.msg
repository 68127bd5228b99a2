# A convex polygon in the plane of the header's frame (normally "map"), metres.
# Two equivalent forms are carried so that consumers need no geometry code:
#   vertices, counter-clockwise, not repeating the first vertex; and
#   the half-plane form A x <= b, one row per edge, each row of A a unit outward normal,
#   stored row-major in a (2 * number of rows) array.

# Stable id of the polygon (an obstacle's id, or the index of a feasible set); -1 if none.
int32 id -1
geometry_msgs/Point32[] vertices
float64[] a
float64[] b
