# Defaults of guided_calibration (REP 103: metres, radians, seconds). Every parameter is
# described in the node (ros2 param describe /rfid_guided_calibration <name>) and in
# docs/calibration.md.
/**/rfid_guided_calibration:
  ros__parameters:
    output: ''
    tag_distance: 4.0
    closest: 0.12
    n_stations: 16
    headings:
    - 0.0
    - -0.5
    - 0.5
    - -1.2
    - 1.2
    pointing: base
    antenna.x: 0.0
    antenna.y: 0.0
    antenna.yaw: 0.0
    window: 15.0
    scan_timeout: 120.0
    odom_timeout: 2.0
    liveliness_lease: 0.5
    sensor.reader: ''
    sensor.model: range_table
    sensor.levels: 8
    sensor.intensities_db:
    - 3.0
    - 6.0
    - 9.0
    - 12.0
    sensor.angles:
    - -0.7853981633974483
    - 0.0
    - 0.7853981633974483
    sensor.ranges:
    - 1.0
    - 2.0
    - 3.0
    - 4.0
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
