"""Simulated wheeled mobile robot: executes turn-then-drive windows, publishes
odometry, ground truth and /clock; the headless tools of the simulation."""
