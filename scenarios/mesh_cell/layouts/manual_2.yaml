# Two cameras at opposite corners of the work space, facing its centre, 45 deg down.
cameras:
  - {name: corner_0, position: [0, 0, 2.0], yaw_deg: 39.8, pitch_deg: 45, roll_deg: 0}
  - {name: corner_2, position: [2.4, 2.0, 2.0], yaw_deg: -140.2, pitch_deg: 45, roll_deg: 0}
