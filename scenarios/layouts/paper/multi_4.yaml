# The paper's multi-scenario optimized layout with 4 cameras (on its own cell), from the paper's Table I.
# Table I gives [x, y, pitch, yaw] with pitch from the vertical and a negative
# pitch tilting toward (cos yaw, -sin yaw); ours: pitch_deg = 90 - |pitch|,
# yaw_deg = yaw if pitch >= 0 else -yaw, at z = 2.28 m (tools/paper_layouts.py).
# Table I entries, in order: [0.07, 3.33, -41, 59], [3.68, 3.35, -50, 119], [0.04, 0.1, 54, 42], [3.84, 0.0, 40, 134]
cameras:
- name: cam0
  position: [0.07, 3.33, 2.28]
  yaw_deg: -59.0
  pitch_deg: 49.0
  roll_deg: 0.0
- name: cam1
  position: [3.68, 3.35, 2.28]
  yaw_deg: -119.0
  pitch_deg: 40.0
  roll_deg: 0.0
- name: cam2
  position: [0.04, 0.1, 2.28]
  yaw_deg: 42.0
  pitch_deg: 36.0
  roll_deg: 0.0
- name: cam3
  position: [3.84, 0.0, 2.28]
  yaw_deg: 134.0
  pitch_deg: 50.0
  roll_deg: 0.0
