<launch>
  <!-- The onboard graph (the drone's PC): the onboard tunnel endpoint plus either the
       simulated Crazyflie with its motion capture and thrown ball (driver:=sim) or a real
       Crazyflie's driver: driver:=cflib (nodes/cflib_driver on crazyflie-lib-python, recommended) or
       driver:=crazyflie (crazyflie_ros, deprecated upstream since 2021; sources in catkin_ws.repos).
       roslaunch paced5g_sim onboard.launch key_file:=/path/tunnel.key edge_host:=EDGE edge_port:=47000 -->
  <arg name="driver" default="sim" doc="sim | cflib (a real Crazyflie through crazyflie-lib-python) | crazyflie (through crazyflie_ros)"/>
  <arg name="scenario" default="scenario1" doc="scenario name: config/scenarios/NAME.yaml (sim only)"/>
  <arg name="mismatch" default="" doc="nominal | realistic | stress (sim only; empty: crazyflie.yaml's)"/>
  <arg name="key_file" default="" doc="pre-shared tunnel key file (0600); empty: the tunnel config / env"/>
  <arg name="edge_host" default="127.0.0.1" doc="the edge's (or the link emulator's) address"/>
  <arg name="edge_port" default="47100" doc="UDP port of the edge (or of the link emulator)"/>
  <arg name="uri" default="radio://0/80/2M/E7E7E7E7E7" doc="Crazyflie radio URI (driver:=cflib | crazyflie; cflib also takes fake:// for a dry run without a radio)"/>
  <arg name="ns" default="" doc="driver:=crazyflie: the namespace this launch runs in, without slashes (cf1 when included from a group ns=cf1; empty at the root): crazyflie_ros runs at the root with tf_prefix ns and so subscribes /ns/cmd_vel"/>
  <!-- tests only: the drone PC's clock minus true time [s]; the simulator stamps its odometry with
       it and the onboard tunnel its loop-back stamps (udp_tunnel/clock_offset, set only when not 0) -->
  <arg name="clock_offset" default="0.0" doc="tests only: [s] the drone PC's clock minus true time"/>
  <!-- Motion capture (README "Motion capture"): odometry = the simulator publishes odometry itself;
       transform / pose = a bridge's poses (the simulator's, or vicon_bridge / a PoseStamped bridge on a
       real flight) go through one mocap_to_odometry per object -->
  <arg name="mocap" default="$(eval 'odometry' if driver == 'sim' else 'transform')" doc="odometry (sim only, its default: the simulator's own odometry) | transform (vicon_bridge TransformStamped; a real driver's default) | pose (PoseStamped) through mocap_to_odometry"/>
  <arg name="mocap_balls" default="1" doc="balls tracked by mocap_to_odometry (0-3): obstacle_0 ... on obstacle/odometry"/>
  <arg name="mocap_uav_topic" default="" doc="the bridge's UAV topic; empty: vicon/uav/uav (transform) or mocap/uav/pose (pose)"/>
  <arg name="mocap_occlusions" default="" doc="sim only, transform/pose: YAML list of [t_start, duration] [s, scenario time] without poses"/>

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
    <arg name="mocap_output" value="$(arg mocap)"/>
    <arg name="mocap_occlusions" value="$(arg mocap_occlusions)"/>
  </include>

  <group if="$(eval mocap != 'odometry')">
    <rosparam command="load" file="$(find paced5g_sim)/config/mocap_to_odometry.yaml"/>
    <include file="$(find paced5g_sim)/launch/mocap_to_odometry.launch">
      <arg name="name" value="mocap_uav"/>
      <arg name="input_type" value="$(arg mocap)"/>
      <arg name="input_topic" value="$(arg mocap_uav_topic)"/>
    </include>
    <include if="$(eval int(mocap_balls) > 0)" file="$(find paced5g_sim)/launch/mocap_to_odometry.launch">
      <arg name="name" value="mocap_obstacle_0"/>
      <arg name="input_type" value="$(arg mocap)"/>
    </include>
    <include if="$(eval int(mocap_balls) > 1)" file="$(find paced5g_sim)/launch/mocap_to_odometry.launch">
      <arg name="name" value="mocap_obstacle_1"/>
      <arg name="input_type" value="$(arg mocap)"/>
    </include>
    <include if="$(eval int(mocap_balls) > 2)" file="$(find paced5g_sim)/launch/mocap_to_odometry.launch">
      <arg name="name" value="mocap_obstacle_2"/>
      <arg name="input_type" value="$(arg mocap)"/>
    </include>
  </group>

  <!-- Real flight, cflib (recommended): one node, relative names, so it works in any namespace.
       Odometry comes from the motion capture above (mocap:=transform | pose). -->
  <group if="$(eval driver == 'cflib')">
    <rosparam command="load" file="$(find paced5g_sim)/config/cflib_driver.yaml"/>
    <param name="cflib_driver/uri" value="$(arg uri)"/>
    <node pkg="paced5g_sim" type="cflib_driver" name="cflib_driver" output="screen" required="true"/>
  </group>

  <!-- Real flight, crazyflie_ros: its server subscribes <tf_prefix>/cmd_vel from the namespace it
       runs in, and names its parameters /<tf_prefix>/...; crazyflie_ros's own convention is the
       server at the root with tf_prefix = the drone's namespace, which puts its cmd_vel where the
       tunnel publishes ours (<ns>/cmd_vel; /cmd_vel at the root). -->
  <group if="$(eval driver == 'crazyflie')" ns="/">
    <include file="$(find crazyflie_driver)/launch/crazyflie_server.launch"/>
    <node pkg="crazyflie_driver" type="crazyflie_add" name="crazyflie_add" output="screen">
      <param name="uri" value="$(arg uri)"/>
      <param name="tf_prefix" value="$(arg ns)"/>
      <param name="enable_logging" value="false"/>
    </node>
  </group>
</launch>
