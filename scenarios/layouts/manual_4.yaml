# The paper's manual layout with 4 cameras, from the paper's Table I.
# Table I gives [x, y, pitch, yaw] with pitch from the vertical and a negative
# pitch tilting toward (cos yaw, -sin yaw); ours: pitch_deg = 90 - |pitch|,
# yaw_deg = yaw if pitch >= 0 else -yaw, at z = 2.28 m (tools/paper_layouts.py).
# Table I entries, in order: [0, 0, 60, 45], [4, 0, 60, 135], [4, 3.35, -60, 135], [0, 3.35, -60, 45]
cameras:
- name: corner_0
  position: [0.0, 0.0, 2.28]
  yaw_deg: 45.0
  pitch_deg: 30.0
  roll_deg: 0.0
- name: corner_1
  position: [4.0, 0.0, 2.28]
  yaw_deg: 135.0
  pitch_deg: 30.0
  roll_deg: 0.0
- name: corner_2
  position: [4.0, 3.35, 2.28]
  yaw_deg: -135.0
  pitch_deg: 30.0
  roll_deg: 0.0
- name: corner_3
  position: [0.0, 3.35, 2.28]
  yaw_deg: -45.0
  pitch_deg: 30.0
  roll_deg: 0.0
