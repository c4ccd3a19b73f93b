<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>acm_plant_sim</name>
  <version>0.1.0</version>
  <description>Simulated engine (CAM and 60-2 CAS pulses, engine-side mount motion) and simulated ACM mount with actuator and coil amplifier, on deterministic sim time.</description>
  <maintainer email="acm-maintainers@example.org">ACM maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>acm_msgs</exec_depend>
  <exec_depend>acm_model</exec_depend>
  <exec_depend>acm_graph</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
