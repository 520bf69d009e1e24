"""Headless evaluation of the RFID approach: the evaluator (the nodes' core objects driven
without ROS), the Monte Carlo benchmark, the paper reproduction report, run records and plots."""
