# Defaults of wmr_sim_node (REP 103: metres, radians, seconds).
/**/wmr_sim:
  ros__parameters:
    rate_hz: 20.0
    real_time_factor: 1.0
    initial_x: 0.0
    initial_y: 0.0
    initial_yaw: 0.0
    wheel_separation: 0.3
    max_wheel_speed: 0.5
    max_wheel_accel: 2.0
    cmd_timeout: 0.5
    twist_stamped: false
    slip: 0.0
    distance_scale_stddev: 0.0
    heading_stddev: 0.0
    odom_linear_stddev: 0.0
    odom_angular_stddev: 0.0
    seed: 0
    publish_tf: true
    odom_frame: odom
    base_frame: base_link
    world_frame: world
