"""Executes MotionCommand windows on any base through cmd_vel, closed loop on odometry."""
