# The paper's single-scenario optimized layout with 5 cameras (on its own cell), from the paper's Table I.
# Table I gives [x, y, pitch, yaw] with pitch from the vertical and a negative
# pitch tilting toward (cos yaw, -sin yaw); ours: pitch_deg = 90 - |pitch|,
# yaw_deg = yaw if pitch >= 0 else -yaw, at z = 2.28 m (tools/paper_layouts.py).
# Table I entries, in order: [0.01, 3.28, -52, 57], [3.9, 3.33, -37, 153], [0.01, 0.03, 11, 35], [3.93, 0.1, 53, 137], [2.75, 0.83, 32, 77]
cameras:
- name: cam0
  position: [0.01, 3.28, 2.28]
  yaw_deg: -57.0
  pitch_deg: 38.0
  roll_deg: 0.0
- name: cam1
  position: [3.9, 3.33, 2.28]
  yaw_deg: -153.0
  pitch_deg: 53.0
  roll_deg: 0.0
- name: cam2
  position: [0.01, 0.03, 2.28]
  yaw_deg: 35.0
  pitch_deg: 79.0
  roll_deg: 0.0
- name: cam3
  position: [3.93, 0.1, 2.28]
  yaw_deg: 137.0
  pitch_deg: 37.0
  roll_deg: 0.0
- name: cam4
  position: [2.75, 0.83, 2.28]
  yaw_deg: 77.0
  pitch_deg: 58.0
  roll_deg: 0.0
