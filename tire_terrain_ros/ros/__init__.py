"""ROS 2 layer: node, message conversion, MCAP recording and replay."""
