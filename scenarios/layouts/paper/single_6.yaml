# The paper's single-scenario optimized layout with 6 cameras (on its own cell), from the paper's Table I.
# Table I gives [x, y, pitch, yaw] with pitch from the vertical and a negative
# pitch tilting toward (cos yaw, -sin yaw); ours: pitch_deg = 90 - |pitch|,
# yaw_deg = yaw if pitch >= 0 else -yaw, at z = 2.28 m (tools/paper_layouts.py).
# Table I entries, in order: [0.04, 2.84, -46, 49], [1.49, 3.21, -23, 96], [3.99, 3.26, -50, 153], [0.0, 0.07, 55, 39], [1.69, 0.0, 47, 43], [3.86, 0.24, 35, 121]
cameras:
- name: cam0
  position: [0.04, 2.84, 2.28]
  yaw_deg: -49.0
  pitch_deg: 44.0
  roll_deg: 0.0
- name: cam1
  position: [1.49, 3.21, 2.28]
  yaw_deg: -96.0
  pitch_deg: 67.0
  roll_deg: 0.0
- name: cam2
  position: [3.99, 3.26, 2.28]
  yaw_deg: -153.0
  pitch_deg: 40.0
  roll_deg: 0.0
- name: cam3
  position: [0.0, 0.07, 2.28]
  yaw_deg: 39.0
  pitch_deg: 35.0
  roll_deg: 0.0
- name: cam4
  position: [1.69, 0.0, 2.28]
  yaw_deg: 43.0
  pitch_deg: 43.0
  roll_deg: 0.0
- name: cam5
  position: [3.86, 0.24, 2.28]
  yaw_deg: 121.0
  pitch_deg: 55.0
  roll_deg: 0.0
