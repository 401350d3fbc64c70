<launch>
  <!-- The four control pods of the edge graph (paper Sec. III): trajectory_generator,
       state_estimator, optimizer, mpc. Parameters come from config/*.yaml, keyed by node name
       or by a shared section (uav_model, nmpc: Ts, N) and loaded at the launch root; which
       sections each node reads is paced5g_control.config_files.NODE_SECTIONS. The args below
       override single values when not empty. -->
  <arg name="predictor" default="" doc="rollout | paper | none (state_estimator/predictor)"/>
  <arg name="compensation" default="" doc="true | false: false is the paper's 'without estimator'"/>
  <arg name="disturbance" default="" doc="true | false: false is the paper's model (no observer, d = 0)"/>
  <arg name="solver" default="" doc="rti_hpipm | ipopt | panoc (optimizer/solver)"/>
  <arg name="shape" default="" doc="reference shape (trajectory_generator/shape); empty: config/trajectory.yaml's"/>
  <arg name="hold" default="" doc="[s] take-off hold before the reference starts (trajectory_generator/hold); empty: the config's"/>
  <arg name="cache_dir" default="" doc="compiled-solver cache directory (optimizer/cache_dir); empty: the config's"/>

  <rosparam command="load" file="$(find paced5g_control)/config/model.yaml"/>
  <rosparam command="load" file="$(find paced5g_control)/config/nmpc.yaml"/>
  <rosparam command="load" file="$(find paced5g_control)/config/estimator.yaml"/>
  <rosparam command="load" file="$(find paced5g_control)/config/optimizer.yaml"/>
  <rosparam command="load" file="$(find paced5g_control)/config/mpc.yaml"/>
  <rosparam command="load" file="$(find paced5g_control)/config/trajectory.yaml"/>
  <!-- realtime (paced5g_msgs.realtime): SCHED_FIFO for the 30 Hz path's threads where permitted, gc.freeze -->
  <rosparam command="load" file="$(find paced5g_msgs)/config/realtime.yaml"/>

  <param if="$(eval predictor != '')" name="state_estimator/predictor" value="$(arg predictor)"/>
  <param if="$(eval compensation != '')" name="state_estimator/compensation" value="$(arg compensation)"/>
  <param if="$(eval disturbance != '')" name="state_estimator/disturbance/enabled" value="$(arg disturbance)"/>
  <param if="$(eval solver != '')" name="optimizer/solver" value="$(arg solver)"/>
  <param if="$(eval shape != '')" name="trajectory_generator/shape" value="$(arg shape)"/>
  <param if="$(eval hold != '')" name="trajectory_generator/hold" value="$(arg hold)"/>
  <param if="$(eval cache_dir != '')" name="optimizer/cache_dir" value="$(arg cache_dir)"/>

  <!-- Every node is respawned when it dies (kill -9, a crash, or its master_watch leaving after a
       master restart, paced5g_msgs.master_watch), respawn_delay seconds later: long enough that
       a node failing at start (a bad parameter, a master still coming up) does not spin a core
       of the shared machine, short next to the ~1-2 s a node takes to start anyway. -->
  <arg name="respawn_delay" default="0.5" doc="[s] before a dead edge node is started again"/>
  <node pkg="paced5g_control" type="trajectory_generator" name="trajectory_generator" output="log"
        respawn="true" respawn_delay="$(arg respawn_delay)"/>
  <node pkg="paced5g_control" type="state_estimator" name="state_estimator" output="log"
        respawn="true" respawn_delay="$(arg respawn_delay)"/>
  <node pkg="paced5g_control" type="optimizer" name="optimizer" output="screen"
        respawn="true" respawn_delay="$(arg respawn_delay)"/>
  <node pkg="paced5g_control" type="mpc" name="mpc" output="log"
        respawn="true" respawn_delay="$(arg respawn_delay)"/>

  <!-- The live view for rviz (off in the headless mission): paths, markers and world -> uav at a
       low rate; rviz itself only with rviz:=true (a display is needed). -->
  <arg name="live_view" default="false" doc="true: publish live_view/plan, live_view/reference, live_view/markers and the world -> uav transform"/>
  <arg name="rviz" default="false" doc="true: also start rviz with rviz/paced5g.rviz (needs live_view:=true and a display)"/>
  <group if="$(arg live_view)">
    <rosparam command="load" file="$(find paced5g_control)/config/live_view.yaml"/>
    <node pkg="paced5g_control" type="live_view" name="live_view" output="log"
          respawn="true" respawn_delay="$(arg respawn_delay)"/>
    <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find paced5g_control)/rviz/paced5g.rviz"/>
  </group>

  <!-- diagnostic_aggregator (ROS Noetic: ros-noetic-diagnostic-aggregator; Debian 12 ships none) -->
  <arg name="aggregator" default="false" doc="true: start diagnostic_aggregator with config/aggregator/analyzers_edge.yaml"/>
  <node if="$(arg aggregator)" pkg="diagnostic_aggregator" type="aggregator_node" name="diagnostic_aggregator">
    <rosparam command="load" file="$(find paced5g_control)/config/aggregator/analyzers_edge.yaml"/>
  </node>
</launch>
