# Onboard endpoint of the UDP tunnel (the drone's PC). It dials the edge (in the one-machine
# simulation: the link emulator at 127.0.0.1:47100) and keeps the path open with keepalives.
udp_tunnel:
  role: onboard
  peer: "127.0.0.1:47100"     # edge (or link emulator) host:port
  listen: "0.0.0.0:0"         # port 0: ephemeral, so the endpoint can move to a new source port
  key_file: ""
  key_env: PACED5G_TUNNEL_KEY
  insecure: false
  max_datagram: 1232
  max_message: 65536
  reassembly_timeout: 0.5
  reassembly_max_bytes: 1048576
  reassembly_max_pending: 64
  replay_window: 1024
  keepalive_period: 0.5       # [s] ping period (the edge answers each ping)
  rebind_after: 5.0           # [s] without an authenticated datagram: new source port (0: never)
  stats_period: 1.0
  socket_buffer: 4194304
  command_topic: cmd_stamped  # edge commands: published as cmd_stamped and cmd_vel, looped back
  loopback_topic: cmd_old
  cmd_vel_topic: cmd_vel
  unlock_rate: 10.0           # [Hz] zero-thrust cmd_vel until the first command (0: off)
  clock_offset: 0.0           # [s] tests only: emulates a drone PC whose clock is this many seconds off
  freshness:                  # stale and out-of-order commands are refused (README "Command freshness")
    enabled: true
    window: 10.0              # [s] a_min = min over this long of (onboard clock at receipt - stamp)
    max_age: 0.3              # [s] a - a_min above this: stale
    resync_after: 1.0         # [s] of steady refusals: restart the reference (a clock step)
  failsafe:
    enabled: true
    odometry_topic: uav/odometry
    timeout: 0.25             # [s] without a flown command (firmware: levels at 0.5 s, cuts at 2 s)
    rate: 50.0                # [Hz]
    brake_gain: 3.0           # [1/s] brake first: a = -brake_gain v (horizontal, tilt <= max_tilt) ...
    brake_speed: 0.05         # [m/s] ... until slower than this ...
    brake_time: 1.5           # [s] ... or for this long; the hold point is where it ended
    hold_time: 5.0            # [s] hover at the hold point, then descend: outlasts a respawn (~1-3 s) or a short outage
    descent_rate: 0.3         # [m/s]
    floor: 0.0                # [m]
    cut_height: 0.05          # [m] above the floor: motors off
    odom_timeout: 0.2         # [s]
    blind_thrust: 0.98        # x hover thrust without odometry (a ~0.2 m/s^2 sink)
    blind_time: 2.0           # [s] then motors off
    mass: 0.027               # [kg] (paced5g_control/config/model.yaml uav_model.mass)
  topics:
    # commands are latest-only onboard: a command older than one already applied is never applied
    - {id: 1, name: cmd_stamped, type: paced5g_msgs/ControlStamped, direction: in, latest_only: true, queue_size: 10}
    - {id: 2, name: uav/odometry, type: nav_msgs/Odometry, direction: out, queue_size: 1}
    - {id: 3, name: obstacle/odometry, type: nav_msgs/Odometry, direction: out, queue_size: 1}
    - {id: 4, name: cmd_old, type: paced5g_msgs/ControlStamped, direction: out, subscribe: false}
