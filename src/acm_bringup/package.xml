<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>acm_bringup</name>
  <version>0.1.0</version>
  <description>Launch files of the ACM graph (the idle closed loop on sim time, the vehicle-bag replay, two mounts, the nodes for a standard bag player) and viewer layouts (Foxglove, PlotJuggler).</description>
  <maintainer email="acm-maintainers@example.org">ACM maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>launch</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>acm_plant_sim</exec_depend>
  <exec_depend>acm_estimator</exec_depend>
  <exec_depend>acm_controller</exec_depend>
  <exec_depend>acm_bag</exec_depend>

  <test_depend>acm_tools</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
