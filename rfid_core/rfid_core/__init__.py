"""ROS-free models shared by the RFID approach nodes.

Nothing in this package imports rclpy: units, the reader's sensor model and the robot's
kinematics are plain Python + numpy, so the nodes, the headless evaluator and the tests all
run the very same code.
"""
