"""direct_publish with a subscriber that stopped reading: rospy's own publisher and transport
classes on a socket pair whose reader never reads (no master needed). rospy alone blocks the
publishing thread (the tunnel's receive thread) for as long as the reader stalls; with
rosio.BoundedWrites the publish gives up after the timeout and rospy drops the connection."""
import socket
import threading
import time

import pytest

pytest.importorskip("rospy")
from rospy.impl.tcpros_base import TCPROSTransport  # noqa: E402
from rospy.impl.tcpros_pubsub import TCPROSPub  # noqa: E402
from rospy.topics import _PublisherImpl  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from paced5g_tunnel.rosio import BoundedWrites  # noqa: E402

MSG = String(data="x" * 700)     # an odometry's size


class Pub:
    """What BoundedWrites uses of a rospy.Publisher: ``impl`` and ``publish``."""

    def __init__(self, name):
        self.impl = _PublisherImpl(name, String)

    def publish(self, msg):
        self.impl.publish(msg)

    def connect(self, who):
        """A subscriber connection (rospy keeps one per caller id ``who``) whose reader end the
        test holds."""
        mine, theirs = socket.socketpair()
        t = TCPROSTransport(TCPROSPub(self.impl.resolved_name, String), self.impl.resolved_name)
        t.set_socket(mine, who)
        self.impl.add_connection(t)
        return theirs


def test_a_stalled_subscriber_blocks_a_plain_queueless_publish():
    pub = Pub("/plain")
    reader = pub.connect("/stalled")
    done = threading.Event()

    def publish_forever():
        for _ in range(100000):
            pub.publish(MSG)
        done.set()

    t = threading.Thread(target=publish_forever, daemon=True)
    t.start()
    t.join(0.5)
    assert t.is_alive() and not done.is_set()     # stuck in sendall on the full socket
    reader.close()                                 # the subscriber goes away: EPIPE ends it
    t.join(5.0)
    assert not t.is_alive()


@pytest.mark.parametrize("timeout", [0.0, 0.01])
def test_bounded_writes_give_up_after_the_timeout_and_drop_the_connection(timeout):
    pub = Pub("/bounded")
    reader = pub.connect("/stalled")
    healthy = pub.connect("/healthy")
    assert len(pub.impl.connections) == 2
    bw = BoundedWrites(pub, timeout)
    worst, n, got = 0.0, 0, bytearray()
    healthy.setblocking(False)
    while len(pub.impl.connections) == 2 and n < 100000:
        t0 = time.monotonic()
        bw.publish(MSG)
        worst = max(worst, time.monotonic() - t0)
        n += 1
        try:
            got += healthy.recv(1 << 20)               # the healthy subscriber keeps reading
        except BlockingIOError:
            pass
    assert [c.endpoint_id for c in pub.impl.connections] == ["/healthy"] and 0 < n < 100000
    assert worst < timeout + 0.1, worst                 # one timeout plus scheduling
    before = n
    for _ in range(50):                                 # the receive path goes on for the others
        bw.publish(MSG)
        try:
            got += healthy.recv(1 << 20)
        except BlockingIOError:
            pass
    healthy.setblocking(True)
    healthy.settimeout(5.0)
    want = (before + 50) * (len(MSG.data) + 8)          # each: 4 B length prefix + 4 B string length + data
    while len(got) < want:
        got += healthy.recv(1 << 20)
    assert len(got) == want
    reader.close()
    healthy.close()


def test_connections_are_armed_once_per_list():
    pub = Pub("/armed")
    a = pub.connect("/a")
    bw = BoundedWrites(pub, 0.05)
    bw.publish(MSG)
    assert [c.socket.gettimeout() for c in pub.impl.connections] == [0.05]
    b = pub.connect("/b")                                   # rospy copies the list on a change
    bw.publish(MSG)
    assert [c.socket.gettimeout() for c in pub.impl.connections] == [0.05, 0.05]
    a.close()
    b.close()
