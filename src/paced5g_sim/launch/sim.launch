<launch>
  <!-- The onboard side's stand-in for the drone and the motion capture (onboard master). -->
  <arg name="scenario" default="scenario1" doc="name of a file in config/scenarios, without .yaml"/>
  <arg name="scenario_file" default="$(find paced5g_sim)/config/scenarios/$(arg scenario).yaml" doc="path of the scenario YAML (default from scenario)"/>
  <arg name="real_time_factor" default="1.0" doc="simulated seconds per wall second (1.0: real time)"/>
  <arg name="publish_clock" default="false" doc="true: publish /clock (use_sim_time runs)"/>
  <arg name="stats_file" default="" doc="path to write the simulator's counters at exit; empty: none"/>
  <arg name="mismatch" default="" doc="model-mismatch preset: nominal | realistic | stress (empty: config/crazyflie.yaml's)"/>
  <arg name="clock_offset" default="0.0" doc="[s] added to the odometry stamps (tests: a drone PC clock that is off)"/>
  <arg name="mocap_output" default="" doc="odometry (the simulator estimates the velocity) | transform | pose (a bridge's poses for mocap_to_odometry); empty: crazyflie.yaml's"/>
  <arg name="mocap_occlusions" default="" doc="transform/pose only: YAML list of [t_start, duration] [s, scenario time] with no poses; empty: crazyflie.yaml's"/>
  <!-- config files are keyed by node name, so they load at the launch root -->
  <rosparam command="load" file="$(find paced5g_sim)/config/crazyflie.yaml"/>
  <rosparam command="load" ns="crazyflie_sim/scenario" file="$(arg scenario_file)"/>
  <param name="crazyflie_sim/real_time_factor" value="$(arg real_time_factor)"/>
  <param name="crazyflie_sim/publish_clock" value="$(arg publish_clock)"/>
  <param name="crazyflie_sim/stats_file" value="$(arg stats_file)"/>
  <param name="crazyflie_sim/clock_offset" type="double" value="$(arg clock_offset)"/>
  <param if="$(eval mismatch != '')" name="crazyflie_sim/mismatch" type="str" value="$(arg mismatch)"/>
  <param if="$(eval mocap_output != '')" name="crazyflie_sim/mocap/output" type="str" value="$(arg mocap_output)"/>
  <rosparam if="$(eval mocap_occlusions != '')" param="crazyflie_sim/mocap/occlusions" subst_value="true">$(arg mocap_occlusions)</rosparam>
  <node pkg="paced5g_sim" type="crazyflie_sim" name="crazyflie_sim" output="screen" required="true"/>
</launch>
