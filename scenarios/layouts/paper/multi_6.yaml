# The paper's multi-scenario optimized layout with 6 cameras (on its own cell), from the paper's Table I.
# Table I gives [x, y, pitch, yaw] with pitch from the vertical and a negative
# pitch tilting toward (cos yaw, -sin yaw); ours: pitch_deg = 90 - |pitch|,
# yaw_deg = yaw if pitch >= 0 else -yaw, at z = 2.28 m (tools/paper_layouts.py).
# Table I entries, in order: [0.02, 2.98, -44, 28], [1.52, 3.33, -37, 101], [3.98, 3.28, -49, 153], [0.12, 0.1, 53, 48], [1.46, 0.0, 41, 36], [3.93, 0.24, 20, 124]
cameras:
- name: cam0
  position: [0.02, 2.98, 2.28]
  yaw_deg: -28.0
  pitch_deg: 46.0
  roll_deg: 0.0
- name: cam1
  position: [1.52, 3.33, 2.28]
  yaw_deg: -101.0
  pitch_deg: 53.0
  roll_deg: 0.0
- name: cam2
  position: [3.98, 3.28, 2.28]
  yaw_deg: -153.0
  pitch_deg: 41.0
  roll_deg: 0.0
- name: cam3
  position: [0.12, 0.1, 2.28]
  yaw_deg: 48.0
  pitch_deg: 37.0
  roll_deg: 0.0
- name: cam4
  position: [1.46, 0.0, 2.28]
  yaw_deg: 36.0
  pitch_deg: 49.0
  roll_deg: 0.0
- name: cam5
  position: [3.93, 0.24, 2.28]
  yaw_deg: 124.0
  pitch_deg: 70.0
  roll_deg: 0.0
