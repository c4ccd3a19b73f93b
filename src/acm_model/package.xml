<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>acm_model</name>
  <version>0.1.0</version>
  <description>Shared physics of the active engine mount: hydraulic mount model (Eqs. 1-11) in frequency and time domain, Maxwell actuator force law (Eq. 13), coil electrics, parameters of Tables 2 and 3.</description>
  <maintainer email="acm-maintainers@example.org">ACM maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
