"""The ROS 2 nodes of the suite: thin rclpy nodes (parameters and messages at the edge, the model computes).

`common` holds what every node shares (parameters, the one model, health counters, main()).
"""
