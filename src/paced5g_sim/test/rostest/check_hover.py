#!/usr/bin/env python3
"""rostest node: unlock the simulated Crazyflie, hold a constant hover PWM, check the altitude.

The UAV starts held at 0.8 m (scenario hover_test) and is let go when its motors spin up. The
hover command is open loop: Förster's thrust map at m g, as an integer PWM like the driver
sends. The altitude must stay within 2 cm for 10 s.
"""
import sys
import threading
import unittest

import rospy
import rostest
from geometry_msgs.msg import Twist

from paced5g_msgs.crazyflie_cmd import thrust_to_pwm
from paced5g_msgs.msg import SimGroundTruth


class HoverTest(unittest.TestCase):
    def test_constant_hover_pwm_holds_altitude(self):
        mass = rospy.get_param("crazyflie_sim/physics/mass")
        g = rospy.get_param("crazyflie_sim/physics/gravity")
        z0 = rospy.get_param("crazyflie_sim/scenario/uav/start")[2]
        duration = float(rospy.get_param("~duration", 10.0))
        hover = float(round(thrust_to_pwm(mass * g)))
        lock = threading.Lock()
        z = []
        released = threading.Event()

        def on_truth(msg):
            with lock:
                if not msg.motors_locked:
                    released.set()
                if released.is_set():
                    z.append((msg.header.stamp.to_sec(), msg.position.z))

        rospy.Subscriber("sim/ground_truth", SimGroundTruth, on_truth, queue_size=1000, tcp_nodelay=True)
        pub = rospy.Publisher("cmd_vel", Twist, queue_size=10)
        deadline = rospy.Time.now() + rospy.Duration(20.0)
        while pub.get_num_connections() == 0 and rospy.Time.now() < deadline:
            rospy.sleep(0.05)
        self.assertGreater(pub.get_num_connections(), 0, "crazyflie_sim never subscribed to cmd_vel")
        rate = rospy.Rate(100)
        for _ in range(20):                      # unlock: zero thrust, as crazyflie_ros does first
            pub.publish(Twist())
            rate.sleep()
        cmd = Twist()
        cmd.linear.z = hover
        self.assertTrue(self._send_until(pub, cmd, rate, released.is_set, 5.0), "motors never released")
        self._send_until(pub, cmd, rate, lambda: self._span(z, lock) >= duration, duration + 20.0)
        with lock:
            t_end = z[0][0] + duration
            window = [h for t, h in z if t <= t_end]
        self.assertGreaterEqual(self._span(z, lock), duration)
        dev = max(abs(h - z0) for h in window)
        rospy.loginfo("hover: %d samples over %.1f s, max |z - %.2f| = %.4f m", len(window), duration, z0, dev)
        self.assertLess(dev, 0.02)

    @staticmethod
    def _span(z, lock):
        with lock:
            return z[-1][0] - z[0][0] if len(z) > 1 else 0.0

    @staticmethod
    def _send_until(pub, cmd, rate, done, timeout):
        end = rospy.Time.now() + rospy.Duration(timeout)
        while not done() and rospy.Time.now() < end and not rospy.is_shutdown():
            pub.publish(cmd)
            rate.sleep()
        return done()


if __name__ == "__main__":
    rospy.init_node("check_hover")
    rostest.rosrun("paced5g_sim", "check_hover", HoverTest, sys.argv)
