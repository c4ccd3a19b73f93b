<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>acm_controller</name>
  <version>0.1.0</version>
  <description>Model-based feed-forward ACM controller (anti-vibration force through T_yc, current shaping Eqs. 17-18, limits, watchdog) and an FxLMS full-sensor peer.</description>
  <maintainer email="acm-maintainers@example.org">ACM maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>acm_msgs</exec_depend>
  <exec_depend>acm_model</exec_depend>
  <exec_depend>acm_graph</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
