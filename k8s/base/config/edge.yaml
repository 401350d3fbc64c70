# Edge endpoint of the UDP tunnel (one pod; the only port the edge exposes). Loaded at the
# launch root and by the Kubernetes ConfigMap. The topic table (id, name, type) must match
# config/onboard.yaml with the directions swapped: the endpoints refuse a peer whose table differs.
udp_tunnel:
  role: edge
  listen: "0.0.0.0:47000"     # UDP host:port to bind
  key_file: ""                # pre-shared key file (Kubernetes Secret); empty: env var key_env
  key_env: PACED5G_TUNNEL_KEY
  insecure: false             # true runs WITHOUT encryption/authentication (test benches only; logs loudly)
  max_datagram: 1232          # UDP payload bytes sent and accepted (1280-byte IPv6 minimum MTU - 48)
  max_message: 65536          # largest serialized message [B]
  reassembly_timeout: 0.5     # [s]
  reassembly_max_bytes: 1048576
  reassembly_max_pending: 64
  replay_window: 1024         # datagrams
  stats_period: 1.0           # [s] tunnel/stats
  socket_buffer: 4194304      # [B] SO_RCVBUF/SO_SNDBUF request (capped by net.core.rmem_max)
  # Topic options: latest_only (in), rate_limit [msg/s], queue_size (rospy queues; unused with
  # direct_publish), subscribe (out), direct_publish (in; on here): publish synchronously from the
  # receive thread instead of through rospy's queue thread per subscriber -- less CPU per message
  # and a lower latency (README "Performance"). Safe because its writes never wait: a subscriber
  # whose socket buffer is full (a hung pod, a stuck rosbag) is disconnected and reconnects,
  # instead of stalling the whole receive path (rosio.BoundedWrites).
  topics:
    - {id: 1, name: cmd_stamped, type: paced5g_msgs/ControlStamped, direction: out, queue_size: 10}
    - {id: 2, name: uav/odometry, type: nav_msgs/Odometry, direction: in, latest_only: true, queue_size: 1, direct_publish: true}
    - {id: 3, name: obstacle/odometry, type: nav_msgs/Odometry, direction: in, latest_only: true, queue_size: 1, direct_publish: true}
    - {id: 4, name: cmd_old, type: paced5g_msgs/ControlStamped, direction: in, queue_size: 10, direct_publish: true}
