<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cfcs_msgs</name>
  <version>0.1.0</version>
  <description>Messages and services of the coevolutionary fuzzy classifier system (Handa et al. 2001): the rule base and its explanation on /cfcs/rules, episode status, episode reset and end, learner state files.</description>
  <maintainer email="cfcs@example.org">CFCS developers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
