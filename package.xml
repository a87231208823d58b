<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>manip_design</name>
  <version>0.1.0</version>
  <description>
    Kinematics, dynamics and link-length optimisation of a planar 2-DoF parallelogram arm
    (pallet loader), served as ROS 2 services, actions and topics.
  </description>
  <maintainer email="maintainers@manip-design.org">manip_design maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
