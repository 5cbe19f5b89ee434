# The paper's multi-scenario optimized layout with 5 cameras (on its own cell), from the paper's Table I.
# Table I gives [x, y, pitch, yaw] with pitch from the vertical and a negative
# pitch tilting toward (cos yaw, -sin yaw); ours: pitch_deg = 90 - |pitch|,
# yaw_deg = yaw if pitch >= 0 else -yaw, at z = 2.28 m (tools/paper_layouts.py).
# Table I entries, in order: [0.01, 3.35, -48, 56], [3.77, 3.25, -36, 146], [0.0, 0.06, 6, 35], [3.9, 0.01, 48, 137], [2.69, 0.82, 31, 76]
cameras:
- name: cam0
  position: [0.01, 3.35, 2.28]
  yaw_deg: -56.0
  pitch_deg: 42.0
  roll_deg: 0.0
- name: cam1
  position: [3.77, 3.25, 2.28]
  yaw_deg: -146.0
  pitch_deg: 54.0
  roll_deg: 0.0
- name: cam2
  position: [0.0, 0.06, 2.28]
  yaw_deg: 35.0
  pitch_deg: 84.0
  roll_deg: 0.0
- name: cam3
  position: [3.9, 0.01, 2.28]
  yaw_deg: 137.0
  pitch_deg: 42.0
  roll_deg: 0.0
- name: cam4
  position: [2.69, 0.82, 2.28]
  yaw_deg: 76.0
  pitch_deg: 59.0
  roll_deg: 0.0
