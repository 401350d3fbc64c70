<launch>
  <!-- The onboard graph (the drone's PC): the onboard tunnel endpoint plus either the
       simulated Crazyflie with its motion capture and thrown ball (driver:=sim) or the real
       crazyflie_ros driver (driver:=crazyflie; sources in catkin_ws.repos).
       roslaunch paced5g_sim onboard.launch key_file:=/path/tunnel.key edge_host:=EDGE edge_port:=47000 -->
  <arg name="driver" default="sim" doc="sim | crazyflie"/>
  <arg name="scenario" default="scenario1" doc="scenario name: config/scenarios/NAME.yaml (sim only)"/>
  <arg name="mismatch" default="" doc="nominal | realistic | stress (sim only; empty: crazyflie.yaml's)"/>
  <arg name="key_file" default="" doc="pre-shared tunnel key file (0600); empty: the tunnel config / env"/>
  <arg name="edge_host" default="127.0.0.1" doc="the edge's (or the link emulator's) address"/>
  <arg name="edge_port" default="47100" doc="UDP port of the edge (or of the link emulator)"/>
  <arg name="uri" default="radio://0/80/2M" doc="Crazyflie radio URI (driver:=crazyflie)"/>
  <!-- tests only: the drone PC's clock minus true time [s]; the simulator stamps its odometry with
       it and the onboard tunnel its loop-back stamps (udp_tunnel/clock_offset, set only when not 0) -->
  <arg name="clock_offset" default="0.0" doc="tests only: [s] the drone PC's clock minus true time"/>

  <include file="$(find paced5g_tunnel)/launch/tunnel.launch">
    <arg name="role" value="onboard"/>
    <arg name="key_file" value="$(arg key_file)"/>
    <arg name="peer" value="$(arg edge_host):$(arg edge_port)"/>
    <arg name="required" value="true"/>
  </include>
  <param if="$(eval float(clock_offset) != 0.0)" name="udp_tunnel/clock_offset" type="double"
         value="$(arg clock_offset)"/>

  <include if="$(eval driver == 'sim')" file="$(find paced5g_sim)/launch/sim.launch">
    <arg name="scenario" value="$(arg scenario)"/>
    <arg name="mismatch" value="$(arg mismatch)"/>
    <arg name="clock_offset" value="$(arg clock_offset)"/>
  </include>

  <!-- Real flight: crazyflie_ros subscribes <tf_prefix>/cmd_vel; with an empty prefix that is
       our cmd_vel. Odometry must come from a motion-capture bridge publishing nav_msgs/Odometry
       on uav/odometry (velocity in the world frame; see docs/interfaces.md). -->
  <group if="$(eval driver == 'crazyflie')">
    <include file="$(find crazyflie_driver)/launch/crazyflie_server.launch"/>
    <node pkg="crazyflie_driver" type="crazyflie_add" name="crazyflie_add" output="screen">
      <param name="uri" value="$(arg uri)"/>
      <param name="tf_prefix" value=""/>
      <param name="enable_logging" value="false"/>
    </node>
  </group>
</launch>
