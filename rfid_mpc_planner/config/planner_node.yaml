# Defaults of planner_node (REP 103: metres, radians, seconds). Every parameter is
# described in the node (ros2 param describe /rfid_planner <name>) and in docs/nodes.md.
/**/rfid_planner:
  ros__parameters:
    mode: active
    alpha: 0.5
    eps: 0.3
    standoff: 0.15
    horizon: 2
    w_theta: [1.0, 1.0]
    w_r: [0.0, 1.0]
    window: 10.0
    max_speed: 0.2
    max_turn: 3.141592653589793
    min_distance: 0.1
    scenario_sigma: 1.0
    probe_sharp: 0.06
    probe_inner_sharp: 0.15
    footprint_radius: 0.0
    antenna_x: 0.0
    antenna_y: 0.0
    antenna_yaw: 0.0
    arrival_confidence: 0.5
    safety_sigma: 1.0
    use_range_lower: true
    creep: 0.1
    active_arrival_confidence: 0.5
    scale_stddev: 0.0
    confirm_arrival: true
    confirm_step: 0.05
    confirm_max_step: 0.07
    confirm_tries: 4
    guard_factor: 0.5
    guard_confirmations: 2
    guard_clearance: 0.05
    guard_body: false
    guard_memory: 3
    guard_slow_step: 0.05
    guard_agree_factor: 0.65
    guard_silent_looks: 2
    min_step: 0.01
    max_estimate_age: 5.0
    estimate_timeout: 15.0
    fault_budget: 60.0
    fault_statuses: ['rfid_localizer: localizer', 'rfid_reader: reader']
    # motion: a window ends when the executor reports it; duration: the paper's fixed windows.
    window_end: motion
    liveliness_lease: 0.5
    estimate_lease: 1.0
    search.leg: 1.25
    search.max_legs: 8
    search.max_steps: 20
    search.max_travel: 20.0
    autostart: true
    frame_id: base_link
    # The localizer's sensor model: its read ranges straight ahead are the probe edges.
    sensor.reader: ''
    sensor.model: range_table
    # 8 power levels (rfid_core.sensor_model.level_set: 0.25 .. 4 m; they replace the two
    # lists below); the same value in the reader, the localizer and the planner.
    sensor.levels: 8
    sensor.intensities_db: [3.0, 6.0, 9.0, 12.0]
    sensor.angles: [-0.7853981633974483, 0.0, 0.7853981633974483]
    sensor.ranges: [1.0, 2.0, 3.0, 4.0]
    sensor.beam_half_width: 0.7853981633974483
    sensor.edge_width: 0.0
    sensor.p_miss: 0.0
    sensor.p_false: 0.0
    sensor.offset_dbm: 5.5
    sensor.antenna_gain_dbi: 6.0
    sensor.beamwidth: 1.2217304763960306
    sensor.front_to_back_db: 20.0
    sensor.tag_gain_dbi: 2.0
    sensor.tag_sensitivity_dbm: -18.0
    sensor.frequency_hz: 915000000.0
    sensor.softness_db: 1.0
