# Every arm makes one move and comes back, in open space that the manual 6-camera
# layout (the paper's Table I, converted) sees: every guard decision is clear.
#   drake-occl simulate scenarios/three_arm_cell.yaml \
#     --layout scenarios/layouts/manual_6.yaml --plan scenarios/plans/all_clear.yaml
duration: 7.0
robots:
  arm_a:
    start: ready
    motions:
      - {name: swing_left, start: 0.5, duration: 1.5, to: [0.35, 0, 0, 0, 1.57, 0]}
      - {name: back, start: 2.5, duration: 1.5, to: ready}
  arm_b:
    start: ready
    motions:
      - {name: swing_right, start: 1.0, duration: 1.5, to: [-0.2, 0, 0, 0, 1.57, 0]}
      - {name: back, start: 4.0, duration: 1.5, to: ready}
  arm_c:
    start: ready
    motions:
      - {name: lift, start: 3.0, duration: 1.0, to: [0, -0.3, -0.2, 0, 1.2, 0]}
      - {name: back, start: 5.0, duration: 1.0, to: ready}
