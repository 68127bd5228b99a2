# The localiser's obstacle tracks (topic `obstacle_tracks`), one message per camera frame in which
# obstacles were measured: every confirmed track, sorted by id. The same obstacles (and ids) as on
# `obstacles`, which stays the latched map; this is the stream of their motion estimates.
# header.stamp: the camera frame's stamp (the tracker's time); header.frame_id: "map".
std_msgs/Header header
TrackedObstacle[] obstacles
# As ObstacleArray.outline_bound (m, >= 0): each real obstacle lies inside its pieces grown by it
# (for a moving obstacle between measurements: plus the prediction's error).
float64 outline_bound 0.0
