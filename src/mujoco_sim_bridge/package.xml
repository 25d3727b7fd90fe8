<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mujoco_sim_bridge</name>
  <version>0.1.0</version>
  <description>MuJoCo simulation of the MIT Humanoid with the 1 kHz joint PD loop, behind the hardware bridge's interface.</description>
  <maintainer email="maintainers@example.org">Humanoid walking stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>humanoid_common</exec_depend>
  <!-- actuation can_emulator (hardware in the loop): the firmware emulator and motor map -->
  <exec_depend>motor_bridge</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- from PyPI (no rosdep key; requirements.txt pins them): mujoco -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
