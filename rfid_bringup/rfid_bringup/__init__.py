"""Bringup of the RFID approach: which nodes run with which parameters (one table), the
runner that starts them where ``ros2 launch`` is not available, the launch files, the approach
monitor and the bag recorder."""
