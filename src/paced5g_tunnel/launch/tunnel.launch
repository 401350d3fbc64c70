<launch>
  <!-- One endpoint of the PACED-5G UDP tunnel.
       roslaunch paced5g_tunnel tunnel.launch role:=edge key_file:=/path/tunnel.key
       roslaunch paced5g_tunnel tunnel.launch role:=onboard key_file:=/path/tunnel.key peer:=127.0.0.1:47100
       Empty listen/peer/key_file keep the config file's values. -->
  <arg name="role" default="edge" doc="edge | onboard: which endpoint (selects config/ROLE.yaml)"/>
  <arg name="config" default="$(find paced5g_tunnel)/config/$(arg role).yaml" doc="the endpoint's YAML (default config/ROLE.yaml)"/>
  <arg name="key_file" default="" doc="pre-shared key file (0600); empty: the config's key_file / key_env"/>
  <arg name="listen" default="" doc="host:port to bind; empty: the config's"/>
  <arg name="peer" default="" doc="host:port of the other endpoint (onboard dials it); empty: the config's"/>
  <arg name="insecure" default="false" doc="true: no encryption or authentication (tests on loopback only)"/>
  <arg name="output" default="log" doc="roslaunch output of the node: log | screen"/>
  <arg name="required" default="false" doc="true: the launch ends when the endpoint dies (onboard)"/>
  <!-- a dead endpoint is started again respawn_delay [s] later, unless required (roslaunch
       allows only one of the two) -->
  <arg name="respawn" default="$(eval not required)" doc="start a dead endpoint again (default: when not required)"/>
  <arg name="respawn_delay" default="0.5" doc="[s] before a dead endpoint is started again"/>
  <!-- Leave (and be respawned) when this graph's master restarts (paced5g_msgs.master_watch).
       Off by default onboard: there the endpoint is the arbiter and the link-loss failsafe and
       is required, so leaving would end the onboard graph instead of saving it. -->
  <arg name="master_watch" default="$(eval role != 'onboard')" doc="leave (and be respawned) when this graph's master restarts; default on at the edge"/>

  <!-- config files are keyed by node name, so they load at the launch root -->
  <rosparam command="load" file="$(arg config)"/>
  <!-- the real-time settings of the control path (paced5g_msgs.realtime), read by relative name -->
  <rosparam command="load" file="$(find paced5g_msgs)/config/realtime.yaml"/>
  <!-- set only when off, so an edge launch puts exactly the pods' parameters on the master -->
  <param unless="$(arg master_watch)" name="master_watch/enabled" value="false"/>
  <node pkg="paced5g_tunnel" type="udp_tunnel" name="udp_tunnel" output="$(arg output)" required="$(arg required)"
        respawn="$(arg respawn)" respawn_delay="$(arg respawn_delay)">
    <param name="role" value="$(arg role)"/>
    <param name="insecure" value="$(arg insecure)"/>
    <param name="key_file" value="$(arg key_file)" if="$(eval key_file != '')"/>
    <param name="listen" value="$(arg listen)" if="$(eval listen != '')"/>
    <param name="peer" value="$(arg peer)" if="$(eval peer != '')"/>
  </node>
</launch>
