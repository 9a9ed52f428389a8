<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ament package of the two nodes and navc, installed by scripts/install_ament.sh (docs/ros.md,
     "Installing as a ROS 2 package"). The binaries speak DDS themselves (ros2-client): no rcl, rclcpp
     or rmw at run time. The exec_depends are the interface packages whose types they publish,
     subscribe or serve (tests/python/test_ament.py checks them against src/), and what the launch
     file imports. -->
<package format="3">
  <name>nav_correction</name>
  <version>0.1.0</version>
  <description>ROS 2 navigation-correction node: INS error estimation (Kalman, adaptive, Jazwinski, bank) from GNSS, Doppler and gyro precession angles, with a platform simulator</description>
  <maintainer email="dev@nav-correction.local">nav_correction developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <build_depend>cargo</build_depend>

  <exec_depend>nav_correction_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
