<?xml version="1.0"?>
<!-- Package manifest so that Drake's PackageMap.AddPackageXml() can resolve
     package://drake_occl_models/<file> URLs to this folder. -->
<package format="2">
  <name>drake_occl_models</name>
  <version>0.1.0</version>
  <description>Models for drake-occl</description>
  <maintainer email="drake-occl@example.com">drake-occl developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
