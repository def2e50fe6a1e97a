<?xml version="1.0"?>
<package format="2">
  <name>push_servo</name>
  <version>0.1.0</version>
  <description>
    SDF models for push_servo: a primitive-geometry KUKA iiwa14, two pushing
    tools, the table and the pushed box.
  </description>
  <maintainer email="push-servo@example.com">push_servo maintainers</maintainer>
  <license>BSD-3-Clause</license>
</package>
