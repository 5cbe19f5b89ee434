# The paper's manual layout with 6 cameras (Table I), in our conventions:
# cameras at the top corners of the work space facing its centre, 40 deg down
# a fifth at the top centre looking straight down
# a sixth at the centre of the long side y = 0 that holds two arms
cameras:
  - {name: corner_0, position: [0, 0, 2.28], yaw_deg: 39.9, pitch_deg: 40, roll_deg: 0}
  - {name: corner_1, position: [4, 0, 2.28], yaw_deg: 140.1, pitch_deg: 40, roll_deg: 0}
  - {name: corner_2, position: [4, 3.35, 2.28], yaw_deg: -140.1, pitch_deg: 40, roll_deg: 0}
  - {name: corner_3, position: [0, 3.35, 2.28], yaw_deg: -39.9, pitch_deg: 40, roll_deg: 0}
  - {name: top_centre, position: [2.0, 1.675, 2.28], yaw_deg: 90, pitch_deg: 90, roll_deg: 0}
  - {name: long_side, position: [2.0, 0.0, 2.28], yaw_deg: 90, pitch_deg: 45, roll_deg: 0}
