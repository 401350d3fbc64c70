"""stats.health: the tunnel's diagnostic_msgs status, from a snapshot (ROS-free)."""
from paced5g_tunnel.config import TopicSpec
from paced5g_tunnel.stats import Stats, health


def _snapshot(seen=0.2, drops=()):
    st = Stats("edge", [TopicSpec(id=2, name="uav/odometry", type="nav_msgs/Odometry", direction="in")])
    st.snapshot(0.0)
    st.topics[2].messages = 150
    for reason in drops:
        st.drop(reason)
    st.drop("decode", 2)
    return st.snapshot(1.5, "127.0.0.1:4000", seen)


def test_a_paired_endpoint_is_ok_and_its_counters_are_flat():
    ok, message, values = health(_snapshot(drops=("replay", "replay")), peer_timeout=1.0)
    assert ok, message
    assert values["uav/odometry.messages"] == 150
    assert abs(values["uav/odometry.rate"] - 100.0) < 1e-9
    assert values["uav/odometry.drops.decode"] == 1
    assert values["drops.replay"] == 2
    assert values["peer"] == "127.0.0.1:4000"


def test_silence_insecure_and_a_failsafe_are_not_ok():
    for kwargs, seen, text in (({}, 1.6, "1.6 s"), ({}, -1.0, "ever"), ({"insecure": True}, 0.1, "INSECURE"),
                               ({"arbiter": "failsafe:brake"}, 0.1, "failsafe:brake")):
        ok, message, values = health(_snapshot(seen), peer_timeout=1.0, **kwargs)
        assert not ok and text in message, (kwargs, message)
    ok, _, values = health(_snapshot(), peer_timeout=1.0, arbiter="edge")
    assert ok and values["arbiter"] == "edge"
