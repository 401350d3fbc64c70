<launch>
  <!-- One mocap_to_odometry instance: one tracked object's bridge poses to its odometry
       (paced5g_sim/mocap_odometry.py). Included by onboard.launch once per object; the parameters
       are config/mocap_to_odometry.yaml's section of the node's name, which onboard.launch loads. -->
  <arg name="name" default="mocap_uav" doc="node name, its section in config/mocap_to_odometry.yaml: mocap_uav | mocap_obstacle_0 | mocap_obstacle_1 | mocap_obstacle_2"/>
  <arg name="input_type" default="transform" doc="transform (vicon_bridge TransformStamped) | pose (PoseStamped: mocap_optitrack, motion_capture_tracking)"/>
  <arg name="input_topic" default="" doc="the bridge's topic for this object; empty: the YAML's (default vicon/CHILD/CHILD or mocap/CHILD/pose)"/>
  <param name="$(arg name)/input_type" type="str" value="$(arg input_type)"/>
  <param if="$(eval input_topic != '')" name="$(arg name)/input_topic" type="str" value="$(arg input_topic)"/>
  <node pkg="paced5g_sim" type="mocap_to_odometry" name="$(arg name)" output="screen" respawn="true"/>
</launch>
