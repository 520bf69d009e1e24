"""ROS-free model predictive planner that drives the robot to the RFID tag."""
