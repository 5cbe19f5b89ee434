<?xml version="1.0"?>
<package format="2">
  <name>mesh_arm_description</name>
  <version>0.1.0</version>
  <description>A 4-axis example arm with STL, COLLADA and PLY meshes (drake-occl).</description>
  <maintainer email="drake-occl@example.com">drake-occl</maintainer>
  <license>BSD-3-Clause</license>
</package>
