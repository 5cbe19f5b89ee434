# The paper's Figure 8: a worker walks in and stands in front of arm_b, hiding
# the space arm_b is about to sweep from the cameras; the guard warns on that
# motion, and only on it.
#   drake-occl simulate scenarios/three_arm_cell.yaml \
#     --layout scenarios/layouts/manual_6.yaml --plan scenarios/plans/person_hides_path.yaml \
#     --threshold 0.0005
duration: 7.0
robots:
  arm_a:
    start: ready
    motions:
      - {name: swing_left, start: 0.5, duration: 1.5, to: [0.6, 0, 0, 0, 1.57, 0]}
  arm_b:
    start: ready
    motions:
      - {name: to_table, start: 4.0, duration: 1.5, to: [0.75, 0.3, 0.0, 0, 1.57, 0]}
intruders:
  - name: worker
    model: package://drake_occl_models/person.sdf
    waypoints:
      - {time: 1.0, xy: [4.6, 1.5]}
      - {time: 3.0, xy: [2.7, 1.1]}
