# A planar trajectory as a clamped B-spline of the flat outputs (x, y) in header.frame_id, metres.
# The curve is defined for t in [start_time, start_time + horizon]; knots are seconds relative
# to start_time. control_points[i] = (alpha_i, beta_i); z is unused (0).

uint8 SOLVER_OK=0
uint8 SOLVER_FAILED=1
uint8 SOLVER_FALLBACK=2   # the previous certified trajectory is being followed
uint8 SOLVER_STOPPING=3   # controlled stop

std_msgs/Header header
builtin_interfaces/Time start_time
uint8 degree
float64[] knots
geometry_msgs/Point[] control_points
# Horizon length, seconds.
float64 horizon
uint8 solver_status
uint32 iterations
# Wall-clock solve time, seconds.
float64 solve_time
