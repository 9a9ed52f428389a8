<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- tf2_msgs for the PyPI Jazzy venv (scripts/jazzy_env.sh), which has no wheel of it: the one
     message /tf carries, TFMessage, with the definition of ROS 2's tf2_msgs (geometry2). Wire-
     and type-compatible with the real package's TFMessage; its srv/action are left out. -->
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>tf2_msgs/msg/TFMessage (the /tf message) built from its ROS 2 definition.</description>
  <maintainer email="dev@nav-correction.local">nav_correction developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
