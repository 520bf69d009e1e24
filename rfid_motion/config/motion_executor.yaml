# Defaults of motion_executor (REP 103: metres, radians, seconds).
/**/motion_executor:
  ros__parameters:
    rate_hz: 20.0
    max_linear_speed: 0.25
    max_angular_speed: 1.0
    linear_accel: 0.5
    angular_accel: 2.0
    heading_tolerance: 0.01
    distance_tolerance: 0.005
    heading_gain: 2.0
    odom_timeout: 0.5
    response_delay: 0.0
    max_window: 15.0
    max_command_age: 1.0
    max_future: 0.5
    conflict_window: 30.0
    follow_timeout: 1.0
    idle_zero_ticks: 3
    command_lease: 1.0
    twist_stamped: auto
    odom_frame: ''
    safety_required: false
    base_frame: base_link
    dry_run: false
