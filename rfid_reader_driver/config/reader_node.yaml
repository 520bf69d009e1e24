# Defaults of reader_node (REP 103: metres, radians, seconds). Every parameter is
# described in the node (ros2 param describe /rfid_reader <name>) and in docs/nodes.md.
/**/rfid_reader:
  ros__parameters:
    backend: sim
    frame_id: base_link
    read_period: 0.1
    scan_when_still: true
    still_speed: 0.005
    tag_epc: E28011606000020663A1B2C3
    tag_x: 1.2
    tag_y: -1.5
    seed: 0
    sim.truth: nominal
    sim.range_scale: 1.0
    sim.truth_seed: 0
    sim.rssi_noise_db: 2.0
    target_epc: ''
    serial.port: /dev/ttyUSB0
    serial.baudrate: 115200
    serial.attempts: 3
    # The 8 levels span -9.04 .. 12 dB: 2.96 .. 24 dBm on a 26 dBm M100.
    serial.power_offset_dbm: 12.0
    serial.max_power_dbm: 26.0
    serial.timeout: 0.3
    pointing: none
    pan_tolerance: 0.02
    pan_timeout: 5.0
    base_turn_duration: 5.0
    base_scan_pause: 2.0
    liveliness_lease: 0.5
    autostart: true
    failure_window: 5.0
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
    llrp.host: ''
    llrp.port: 5084
    llrp.power_offset_dbm: 18.0
    llrp.ports: [1]
    llrp.port_angles: [0.0]
    llrp.dwell: 0.05
    llrp.timeout: 1.0
    llrp.keepalive_interval: 0.25
    llrp.link_timeout: 1.0
    llrp.power_tolerance_db: 0.2
    llrp.impinj_extensions: true
