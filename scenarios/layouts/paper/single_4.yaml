# The paper's single-scenario optimized layout with 4 cameras (on its own cell), from the paper's Table I.
# Table I gives [x, y, pitch, yaw] with pitch from the vertical and a negative
# pitch tilting toward (cos yaw, -sin yaw); ours: pitch_deg = 90 - |pitch|,
# yaw_deg = yaw if pitch >= 0 else -yaw, at z = 2.28 m (tools/paper_layouts.py).
# Table I entries, in order: [0.41, 3.32, -43, 65], [3.64, 3.34, -48, 120], [0.08, 0.16, 46, 43], [4.0, 0.04, 48, 135]
cameras:
- name: cam0
  position: [0.41, 3.32, 2.28]
  yaw_deg: -65.0
  pitch_deg: 47.0
  roll_deg: 0.0
- name: cam1
  position: [3.64, 3.34, 2.28]
  yaw_deg: -120.0
  pitch_deg: 42.0
  roll_deg: 0.0
- name: cam2
  position: [0.08, 0.16, 2.28]
  yaw_deg: 43.0
  pitch_deg: 44.0
  roll_deg: 0.0
- name: cam3
  position: [4.0, 0.04, 2.28]
  yaw_deg: 135.0
  pitch_deg: 42.0
  roll_deg: 0.0
