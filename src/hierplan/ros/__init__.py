"""ROS 2 adapter helpers shared by the hierplan node packages.

This is the only part of ``src/hierplan`` that imports rclpy and the generated messages; no
core module imports it, so the algorithms stay usable and testable without ROS.

- :mod:`hierplan.ros.qos` -- the QoS of every topic in the contract (README, "Topics").
- :mod:`hierplan.ros.convert` -- core types <-> hierplan_msgs / geometry_msgs.
- :mod:`hierplan.ros.node` -- ``run_node`` (the Jazzy spin/shutdown pattern) and status helpers.
"""
