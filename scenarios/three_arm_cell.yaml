# The three-arm cell of "Occlusion Handling for Industrial Robots" (Section V):
# a 4 m x 3.35 m x 2 m work space, two arms along the long side y = 0, one
# opposite, a shared table in the middle and a part bin beside each arm, seen
# by RealSense D435-like depth cameras mounted at 2.28 m.
directives:
  - add_model: {name: floor, file: package://drake_occl_models/floor.sdf}
  - add_weld: {parent: world, child: floor::base}
  - add_model: {name: arm_a, file: package://drake_occl_models/industrial_arm.sdf}
  - add_weld:
      parent: world
      child: arm_a::base
      X_PC: {translation: [1.0, 0.6, 0.0], rotation: !Rpy {deg: [0, 0, 90]}}
  - add_model: {name: arm_b, file: package://drake_occl_models/industrial_arm.sdf}
  - add_weld:
      parent: world
      child: arm_b::base
      X_PC: {translation: [3.0, 0.6, 0.0], rotation: !Rpy {deg: [0, 0, 90]}}
  - add_model: {name: arm_c, file: package://drake_occl_models/industrial_arm.sdf}
  - add_weld:
      parent: world
      child: arm_c::base
      X_PC: {translation: [2.0, 2.75, 0.0], rotation: !Rpy {deg: [0, 0, -90]}}
  - add_model: {name: shared_table, file: package://drake_occl_models/table.sdf}
  - add_weld:
      parent: world
      child: shared_table::base
      X_PC: {translation: [2.0, 1.675, 0.0]}
  - add_model: {name: bin_a, file: package://drake_occl_models/bin.sdf}
  - add_weld:
      parent: world
      child: bin_a::base
      X_PC: {translation: [0.35, 0.6, 0.0], rotation: !Rpy {deg: [0, 0, 90]}}
  - add_model: {name: bin_b, file: package://drake_occl_models/bin.sdf}
  - add_weld:
      parent: world
      child: bin_b::base
      X_PC: {translation: [3.65, 0.6, 0.0], rotation: !Rpy {deg: [0, 0, 90]}}
  - add_model: {name: bin_c, file: package://drake_occl_models/bin.sdf}
  - add_weld:
      parent: world
      child: bin_c::base
      X_PC: {translation: [3.0, 2.9, 0.0]}
workspace: {min: [0, 0, 0], max: [4.0, 3.35, 2.0], voxel_size: 0.05}
critical_regions:
  # The top of the shared table, where the arms hand parts over. An arm that
  # reaches over the table shades a little of it from every camera, so 95 % of
  # its free space must be seen in every pose.
  - {name: shared_table, min: [1.45, 1.3, 0.75], max: [2.55, 2.05, 0.9], min_covered: 0.95}
camera:
  width: 640
  height: 480
  focal: !FovDegrees {x: 80, y: 58}
  z_near: 0.1
  z_far: 5.0
  renderer_class: !RenderEngineVtkParams {}
downsample: [116, 87]
placement:
  count: 4
  height: 2.28
  roll_deg: 0
  x: [0.0, 4.0]
  y: [0.0, 3.35]
  pitch_deg: [0, 90]
  yaw_deg: [-180, 180]
named_poses:
  # Upper arm vertical, forearm horizontal, the tool pointing straight down.
  ready:
    arm_a: [0, 0, 0, 0, 1.57, 0]
    arm_b: [0, 0, 0, 0, 1.57, 0]
    arm_c: [0, 0, 0, 0, 1.57, 0]
scenarios:
  - name: ready
    poses: [ready]
  - name: one_moves
    aggregate: worst
    random: {count: 10, moving: one, seed: 1}
  - name: all_move
    aggregate: worst
    random: {count: 10, moving: all, seed: 2}
optimizer: {population: 40, generations: 100, seed: 0}
