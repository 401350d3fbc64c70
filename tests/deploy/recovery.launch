<launch>
  <!-- test_recovery.py: two real, cheap edge nodes under roslaunch, respawned as control.launch
       does, and one parameter only this launch file sets (it dies with the master unless a
       node's master_watch restores it). output="screen": the test reads their log lines. -->
  <rosparam command="load" file="$(find paced5g_control)/config/model.yaml"/>
  <rosparam command="load" file="$(find paced5g_control)/config/nmpc.yaml"/>
  <rosparam command="load" file="$(find paced5g_control)/config/estimator.yaml"/>
  <rosparam command="load" file="$(find paced5g_control)/config/trajectory.yaml"/>
  <param name="trajectory_generator/shape" value="hover"/>
  <node pkg="paced5g_control" type="trajectory_generator" name="trajectory_generator" respawn="true" respawn_delay="0.5" output="screen"/>
  <node pkg="paced5g_control" type="state_estimator" name="state_estimator" respawn="true" respawn_delay="0.5" output="screen"/>
</launch>
