# Commanded wheel rim speeds, m/s (positive = forward).
std_msgs/Header header
float64 left
float64 right
