# Defaults of localizer_node (REP 103: metres, radians, seconds). Every parameter is
# described in the node (ros2 param describe /rfid_localizer <name>) and in docs/nodes.md.
/**/rfid_localizer:
  ros__parameters:
    method: adaptive
    lower_quantile: 0.02
    frame_id: base_link
    scan_timeout: 5.0
    odom_wait: 5.0
    base_pointing: false
    base_pointing_tolerance: 0.02
    grid_range_step: 0.01
    grid_bearing_step: 0.008726646259971648
    liveliness_lease: 0.5
    calibration_file: ''
    calibration_scale_prior: true
    markers.outlines: true
    fusion.cell_size: 0.0
    fusion.radius: 0.0
    fusion.drift_per_m: 0.05
    fusion.drift_per_rad: 0.05
    fusion.floor: 0.0001
    fusion.reset_log_ratio: 6.9
    fusion.scale_min: 0.6
    fusion.scale_max: 1.6
    fusion.n_scales: 17
    fusion.scale_sigma: 0.2
    fusion.use_rssi: true
    fusion.rssi_noise_db: 2.0
    fusion.rssi_fading_db: 2.0
    # calibrate fits the module's RSSI offset (a calibration_file sets it)
    fusion.rssi_offset_db: 0.0
    fusion.rssi_offset_sigma_db: 0.0
    fusion.learn_rssi_offset: false
    # the robust RSSI term of docs/belief.md (off here: -32, 0.05 and 0.25 there)
    fusion.rssi_ceiling_dbm: 127.0
    fusion.rssi_outlier_share: 0.0
    fusion.range_sd_share: 0.0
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
    # the belief allows for reads through reflections (the reader's own sensor.p_false is 0)
    sensor.p_false: 0.01
    sensor.offset_dbm: 5.5
    sensor.antenna_gain_dbi: 6.0
    sensor.beamwidth: 1.2217304763960306
    sensor.front_to_back_db: 20.0
    sensor.tag_gain_dbi: 2.0
    sensor.tag_sensitivity_dbm: -18.0
    sensor.frequency_hz: 915000000.0
    sensor.softness_db: 1.0
    antenna.x: 0.0
    antenna.y: 0.0
    antenna.yaw: 0.0
    antenna_frame: rfid_antenna
    world_frame: ''
    odom_frame: ''
