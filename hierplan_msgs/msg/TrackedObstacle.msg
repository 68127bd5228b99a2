# One obstacle as the localiser's tracker estimates it (an element of TrackedObstacleArray), in
# the array header's frame (normally "map"); SI units.

# The obstacle's id: stable across messages and the same as its pieces' ids on `obstacles`.
int32 id -1
# Whether it moves: its velocity differs from zero beyond the filter's noise (a chi-square test
# of the velocity against zero, with a least speed and hysteresis). False: treat it as standing;
# its outline is then the measured one, never extrapolated.
bool moving false
# The filtered centroid of its outline (m; z = 0) and the velocity of that centroid (m/s; z = 0),
# from a constant-velocity Kalman filter on the outline's centroid at the frame stamps.
geometry_msgs/Point position
geometry_msgs/Vector3 velocity
# Row-major 2 x 2 covariances over (x, y): of the position (m^2) and of the velocity (m^2/s^2).
float64[4] position_covariance
float64[4] velocity_covariance
# Seconds from the track's first detection to the header stamp.
float64 age 0.0
# The outline at the header stamp as convex pieces (each carrying this id; their union is the
# obstacle): for a standing obstacle its measured outline; for a moving one the outline measured
# in this frame or, when none was, the last one translated to the predicted position.
ConvexPolygon[] pieces
