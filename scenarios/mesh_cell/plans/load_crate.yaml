# The arm swings over the crate, puts a part down and comes back.
#   drake-occl simulate scenarios/mesh_cell/cell.yaml \
#     --layout scenarios/mesh_cell/layouts/manual_2.yaml --plan scenarios/mesh_cell/plans/load_crate.yaml
duration: 4.0
robots:
  mesh_arm:
    start: ready
    motions:
      - {name: to_crate, start: 0.5, duration: 1.0, to: over_crate}
      - {name: back, start: 2.5, duration: 1.0, to: ready}
