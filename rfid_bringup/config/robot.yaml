# The approach on a real robot: everything a user sets, in one file. Copy it, edit it, and
# start with `scripts/robot_bringup.py --config my_robot.yaml` or
# `ros2 launch rfid_bringup robot_approach.launch.py config:=my_robot.yaml`.
# Units: metres, radians, seconds (REP 103). Any parameter of a node may be added to its
# section (`ros2 param describe /<node> <name>`, or the node's installed YAML); a name the
# node does not declare stops it at start with the list of valid names.

robot:
  # The base's velocity input and odometry (a TurtleBot 4: /cmd_vel and /odom; behind
  # ros2_control's diff_drive_controller: /diff_drive_controller/cmd_vel and
  # /diff_drive_controller/odom).
  cmd_vel_topic: /cmd_vel
  odom_topic: /odom
  # true: scan, locate and plan, but the executor commands no motion (and the antenna stays
  # fixed). turns: the same, but the reader turns the robot in place to each scan angle
  # (pointing: base), so the bearings can be checked; the planner's windows never drive.
  # Set false only after a dry run looked right ("On your robot" in the README, docs/robot.md).
  dry_run: true
  # The robot's body: the radius of its footprint about base_link (m; a TurtleBot 4: 0.17).
  # The planner's eps (stop radius), standoff and min_distance are measured from its edge.
  footprint_radius: 0.0
  # Where the antenna sits on the base (m, ahead and left of base_link) and where it looks
  # (rad from the base's x axis, CCW positive): the localizer takes the scans in this frame,
  # publishes it as the static transform base_link -> rfid_antenna, and gives the estimate
  # in base_link; the planner bounds the tag's distance from the antenna. On a body, mount
  # the antenna on its front edge looking ahead (antenna_x = footprint_radius: docs/robot.md,
  # "Geometry"). Set here only, not in the node sections.
  antenna_x: 0.0
  antenna_y: 0.0
  antenna_yaw: 0.0
  # A guided calibration of this reader, antenna and tag (`ros2 run rfid_localizer
  # guided_calibration`, docs/calibration.md; a relative path is this file's directory's):
  # the reader, the localizer and the planner take their sensor model (sensor.*: the read
  # range per level, the beam) from it, the localizer its RSSI offset too; the node
  # sections then set no sensor.* of their own. Empty: the shipped model.
  calibration_file: ''

rfid_reader:
  ros__parameters:
    # The reader's serial device (a udev symlink is best; see `ls -l /dev/serial/by-id/`).
    serial.port: /dev/ttyUSB0
    serial.baudrate: 115200
    # The tag to approach (hex, as the reader reports it); empty: any tag it hears. An
    # approach_tag goal naming an EPC replaces it at runtime.
    target_epc: ''
    # Transmit power at relative intensity 0 dB (dBm = offset + intensity) and its ceiling
    # (0: from the module's version string, 20 dBm when unknown). The default scan plan,
    # sensor.levels 8 (in the nodes' YAMLs), spans -9.04 .. 12 dB: 2.96 .. 24 dBm here, which
    # needs a 26 dBm module; the reader refuses at start a plan its powers cannot send. On a
    # 20 dBm module use the paper's four levels (sensor.levels: 4 in the reader, localizer and
    # planner sections) with serial.power_offset_dbm 8.
    serial.power_offset_dbm: 12.0
    serial.max_power_dbm: 26.0
    # The robot turns in place to each scan angle (an antenna fixed on the robot). Use pan
    # with a pan unit on rfid/antenna/command, none for a fixed antenna that is not turned.
    pointing: base
    # An LLRP reader (Impinj Speedway / R700, Zebra FX) instead: backend llrp at its address;
    # with an antenna per scan angle (here ports 1, 2, 3 mounted at -45, 0, +45 deg) pointing
    # ports scans without turning the robot. The paper's four levels (sensor.levels: 4 in the
    # reader, localizer and planner sections) fit a 10 .. 30 dBm reader at offset 18 dBm;
    # see docs/llrp.md.
    # backend: llrp
    # llrp.host: 192.168.1.20
    # llrp.power_offset_dbm: 18.0
    # pointing: ports
    # llrp.ports: [1, 2, 3]
    # llrp.port_angles: [-0.7853981633974483, 0.0, 0.7853981633974483]
    pan_tolerance: 0.03
    pan_timeout: 8.0
    base_turn_duration: 6.0

rfid_localizer:
  ros__parameters:
    # The sensor.* model (ranges per intensity and angle) must be the same in the reader and
    # the localizer: measure it with `ros2 run rfid_localizer calibrate` and put it in both.
    # The default localizer (adaptive) also uses the reads' RSSI, which is only as good as
    # the module's RSSI offset (a module that reports weaker than the model makes the tag
    # seem further). Not calibrated, the localizer learns the offset from its scans, from
    # 0 +- 6 dB, and keeps it from one goal to the next (the diagnostics say what it has
    # learnt); calibrate fits it, and a calibration_file with one sets fusion.rssi_offset_db
    # (then keep learning from a tighter prior, e.g. 2 dB, or set learn_rssi_offset false).
    fusion.use_rssi: true
    fusion.learn_rssi_offset: true
    fusion.rssi_offset_sigma_db: 6.0

rfid_planner:
  ros__parameters:
    # Stop within this of the tag (m), and the speed the plan assumes (m/s: at most the
    # executor's max_linear_speed).
    eps: 0.3
    max_speed: 0.2
    window: 10.0
    # How far the search for an unheard tag may lead the robot in all (m).
    search.max_travel: 2.0

motion_executor:
  ros__parameters:
    # The message type on cmd_vel: auto takes the type the base's subscription has on the
    # graph (Twist or TwistStamped); true / false force TwistStamped / Twist.
    twist_stamped: auto
    # Limits: keep them at or below the base's own.
    max_linear_speed: 0.2
    max_angular_speed: 0.8
    linear_accel: 0.5
    angular_accel: 1.5
    # The base's odometry must be newer than this (s), or the executor stops the base.
    odom_timeout: 0.5
    base_frame: base_link
