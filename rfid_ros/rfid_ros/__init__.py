"""rclpy helpers every node of the RFID approach shares: parameters declared from one table,
diagnostics and input counters, QoS profiles, the entry point, message conversions.

The algorithms live in ROS-free packages (rfid_core and each node package's core modules);
this package is the thin layer between them and rclpy.
"""
