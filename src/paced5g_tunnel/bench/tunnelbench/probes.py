"""The probe nodes of parts 2 and 3, one per graph (run as ``bench_tunnel.py --probe edge|onboard``).

Onboard: publishes uav/odometry on a schedule of (rate, seconds) steps, records the cmd_stamped
latency and the cmd_vel each command became. Edge: publishes cmd_stamped at 30 Hz, counts the
odometry per step and times the cmd_old round trip. Each prints its result as a JSON line.
"""
import json
import time

from tunnelbench.common import THRUST0, THRUST_STEP, paced, summary


def odometry_sent(stats, direction):
    """uav/odometry counters of a TunnelStats message."""
    for tp in stats.topics:
        if tp.topic == "uav/odometry" and tp.direction == direction:
            return {"node_messages": tp.messages, "node_drops": int(sum(tp.drop_counts))}
    return {}


def probe_onboard(args):
    """Onboard graph: odometry publisher following ``--schedule``; cmd_stamped one-way latency;
    in ``--loopback`` mode (no tunnel) it republishes cmd_stamped as cmd_old itself."""
    import rospy
    from nav_msgs.msg import Odometry

    from paced5g_msgs.msg import ControlStamped, TunnelStats

    rospy.init_node("bench_onboard_probe")
    from geometry_msgs.msg import Twist

    from paced5g_msgs.crazyflie_cmd import pwm_to_thrust

    lat, stamps, vel_arrival = [], {}, {}
    back = rospy.Publisher("cmd_old", ControlStamped, queue_size=100) if args.loopback else None

    def on_cmd(m):
        now = time.time()
        lat.append(now - m.header.stamp.to_sec())
        stamps[m.seq] = m.header.stamp.to_sec()
        if back is not None:
            back.publish(m)

    def on_vel(m):
        if m.linear.z > 0:
            vel_arrival.setdefault(round((pwm_to_thrust(m.linear.z) - THRUST0) / THRUST_STEP), time.time())

    rospy.Subscriber("cmd_vel", Twist, on_vel, tcp_nodelay=True)
    rospy.Subscriber("cmd_stamped", ControlStamped, on_cmd, tcp_nodelay=True)
    node_stats = {}
    rospy.Subscriber("tunnel/stats", TunnelStats, lambda s: node_stats.update(odometry_sent(s, "out")))
    pub = rospy.Publisher("uav/odometry", Odometry, queue_size=1000)
    m = Odometry()
    m.header.frame_id = "world"
    time.sleep(args.warmup)
    sent = []
    for k, (rate, secs) in enumerate(args.schedule):
        m.child_frame_id = "e%d" % k

        def one(i):
            m.header.stamp = rospy.Time.now()
            pub.publish(m)

        print(json.dumps({"epoch": k, "mark": "start"}), flush=True)
        sent.append(paced(rate, secs, one))
        time.sleep(1.5)   # let the last messages drain (and a tunnel/stats go out) before the count
        print(json.dumps(dict({"epoch": k, "mark": "end"}, **node_stats)), flush=True)
    vel = [vel_arrival[k] - stamps[k] for k in vel_arrival if k in stamps]
    print(json.dumps({"sent": sent, "cmd": summary(lat), "cmd_vel": summary(vel)}), flush=True)


def probe_edge(args):
    """Edge graph: cmd_stamped publisher (30 Hz); odometry latency (epoch 0) and counts per
    epoch; cmd_old round trip."""
    import rospy
    from nav_msgs.msg import Odometry

    from paced5g_msgs.msg import ControlStamped

    rospy.init_node("bench_edge_probe")
    odom_lat, rtt, counts = [], [], {}

    def on_odom(m):
        counts[m.child_frame_id] = counts.get(m.child_frame_id, 0) + 1
        if m.child_frame_id == "e0":
            odom_lat.append(time.time() - m.header.stamp.to_sec())

    rospy.Subscriber("uav/odometry", Odometry, on_odom, tcp_nodelay=True, queue_size=1000)
    rospy.Subscriber("cmd_old", ControlStamped, lambda m: rtt.append(time.time() - m.header.stamp.to_sec()),
                     tcp_nodelay=True)
    pub = rospy.Publisher("cmd_stamped", ControlStamped, queue_size=10)
    c = ControlStamped()
    c.header.frame_id = "world"
    c.thrust = 0.2649
    time.sleep(args.warmup)

    def one(i):
        c.header.stamp = rospy.Time.now()
        c.seq = i + 1
        c.thrust = THRUST0 + THRUST_STEP * c.seq      # lets the onboard probe tell cmd_vel messages apart
        pub.publish(c)

    try:
        if args.commands:
            paced(30.0, args.seconds, one)
        else:
            time.sleep(args.seconds)
        time.sleep(2.0)
    except KeyboardInterrupt:
        pass
    print(json.dumps({"odom": summary(odom_lat), "rtt": summary(rtt), "counts": counts}), flush=True)
