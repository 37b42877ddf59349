<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dac</name>
  <version>0.1.0</version>
  <description>Diversity Actor-Critic for ROS 2: the dac binary, with the learner node (dac learner), the MuJoCo sim node (dac sim), MCAP recording and offline training.</description>
  <maintainer email="dac@example.com">dac maintainers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <!-- The nodes speak dac_msgs (msg/, a package of its own) and the standard messages. -->
  <exec_depend>dac_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
