<?xml version="1.0"?>
<package format="2">
  <name>mesh_arm</name>
  <version>0.0.0</version>
  <description>mesh_arm for Drake, imported by drake-occl import-robot from mesh_arm.urdf</description>
  <maintainer email="nobody@example.com">drake-occl import-robot</maintainer>
  <license>see mesh_arm.urdf</license>
</package>
