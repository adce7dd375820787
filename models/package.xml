<?xml version="1.0"?>
<package format="2">
  <name>sdp_drake_models</name>
  <version>0.1.0</version>
  <description>Arm, gripper, table and scene objects of sdp-drake.</description>
  <maintainer email="dev@sdp-drake.invalid">sdp-drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
