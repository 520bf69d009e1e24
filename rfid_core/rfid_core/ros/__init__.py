"""Small rclpy helpers shared by the nodes: parameters, diagnostics, input counters.

This subpackage is the only part of rfid_core that imports rclpy; the models beside it do not.
"""
