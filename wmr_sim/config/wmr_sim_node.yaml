# Defaults of wmr_sim_node (REP 103: metres, radians, seconds).
/**/wmr_sim:
  ros__parameters:
    rate_hz: 20.0
    real_time_factor: 1.0
    initial_x: 0.0
    initial_y: 0.0
    initial_yaw: 0.0
    max_speed: 0.25
    max_turn_rate: 1.0
    max_window: 15.0
    max_command_age: 1.0
    max_future: 0.5
    conflict_window: 30.0
    command_lease: 1.0
    distance_scale_stddev: 0.0
    heading_stddev: 0.0
    seed: 0
    odom_frame: odom
    base_frame: base_link
    world_frame: world
