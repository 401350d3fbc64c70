<launch>
  <!-- The edge graph (paper Sec. III): the four control pods plus the edge tunnel endpoint.
       The ROS master, the sixth pod, is started separately (roscore, or its own pod; restart it
       on the same port: every node notices, restores the parameters and is respawned, see
       paced5g_control/README.md, "Recovery").
       roslaunch paced5g_control edge.launch key_file:=/path/tunnel.key [compensation:=false] -->
  <arg name="predictor" default="" doc="rollout | paper | none"/>
  <arg name="compensation" default="" doc="false: the paper's 'without estimator'"/>
  <arg name="disturbance" default="" doc="false: no disturbance observer (d = 0, the paper's model)"/>
  <arg name="solver" default="" doc="rti_hpipm | ipopt | panoc"/>
  <arg name="shape" default="" doc="reference shape"/>
  <arg name="hold" default="" doc="take-off hold [s]"/>
  <arg name="cache_dir" default="" doc="compiled-solver cache"/>
  <arg name="key_file" default="" doc="tunnel pre-shared key; empty: tunnel config/env"/>
  <arg name="tunnel_listen" default="" doc="host:port the edge tunnel binds; empty: config/edge.yaml"/>
  <arg name="respawn_delay" default="0.5" doc="[s] before a dead edge node is started again"/>
  <arg name="live_view" default="false" doc="true: the live view for rviz (control.launch)"/>
  <arg name="rviz" default="false" doc="true: also start rviz (needs live_view:=true and a display)"/>
  <arg name="aggregator" default="false" doc="true: diagnostic_aggregator with the edge analyzers (control.launch)"/>

  <include file="$(find paced5g_control)/launch/control.launch" pass_all_args="true"/>
  <include file="$(find paced5g_tunnel)/launch/tunnel.launch">
    <arg name="role" value="edge"/>
    <arg name="key_file" value="$(arg key_file)"/>
    <arg name="listen" value="$(arg tunnel_listen)"/>
    <!-- not required: a dead edge endpoint is respawned like the control nodes (it was
         required, and its death took the whole edge graph down) -->
    <arg name="required" value="false"/>
    <arg name="respawn_delay" value="$(arg respawn_delay)"/>
  </include>
</launch>
