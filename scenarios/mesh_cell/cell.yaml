# A cell built from a vendor's robot description: the 4-axis mesh arm of
# ../mesh_arm_description (STL, COLLADA and PLY meshes, as vendors ship them),
# imported with
#   drake-occl import-robot ../mesh_arm_description/urdf/mesh_arm.urdf --out mesh_arm
# (run in this folder; the description's package.xml names its package), which
# converted the meshes to OBJ and filtered the base's hull against the upper
# arm; and a crate exported from CAD as crate.stl, used directly (converted once
# into the cache). Two cameras at 2 m watch the arm load the crate.
#   drake-occl optimize scenarios/mesh_cell/cell.yaml --out out/mesh_cell
package_xmls: [mesh_arm/package.xml]
directives:
  - add_model: {name: floor, file: package://drake_occl_models/floor.sdf}
  - add_weld: {parent: world, child: floor::base}
  - add_model: {name: mesh_arm, file: package://mesh_arm/mesh_arm.urdf}
  - add_weld: {parent: world, child: mesh_arm::base_link, X_PC: {translation: [0.9, 1.0, 0]}}
  - add_model: {name: crate, file: crate.stl}
  - add_weld:
      parent: world
      child: crate::crate
      X_PC: {translation: [1.75, 1.0, 0.2]}
workspace: {min: [0, 0, 0], max: [2.4, 2.0, 1.6], voxel_size: 0.05}
critical_regions:
  # The space over the crate, where the arm puts parts down.
  - {name: over_crate, min: [1.5, 0.85, 0.4], max: [2.0, 1.15, 0.7], min_covered: 0.9}
camera:
  width: 640
  height: 480
  focal: !FovDegrees {x: 80, y: 58}
  z_near: 0.1
  z_far: 5.0
  renderer_class: !RenderEngineVtkParams {}
downsample: [116, 87]
placement:
  count: 2
  height: 2.0
  x: [0.0, 2.4]
  y: [0.0, 2.0]
  pitch_deg: [10, 90]
  yaw_deg: [-180, 180]
named_poses:
  # Upper arm leaning towards the crate, forearm level: joints by name.
  ready: {mesh_arm: {joint_2: 0.3, joint_3: 1.2}}
  over_crate: {mesh_arm: {joint_2: 0.7, joint_3: 1.5}}
scenarios:
  - {name: ready, poses: [ready, over_crate]}
  - {name: moving, aggregate: worst, random: {count: 6, moving: all, seed: 1}}
optimizer: {population: 16, generations: 20, seed: 0}
