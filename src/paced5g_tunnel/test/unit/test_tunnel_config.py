"""The shipped YAML files parse, agree with each other, and bad settings are refused clearly."""
import pytest
from tunnel_testlib import load_params

from paced5g_tunnel.config import TunnelConfig, parse_address, topic_table_digest


def test_shipped_configs_parse_with_the_documented_defaults():
    e = TunnelConfig.from_dict(load_params("edge"))
    o = TunnelConfig.from_dict(load_params("onboard"))
    assert e.role == "edge" and e.listen == ("0.0.0.0", 47000) and e.peer is None
    assert o.role == "onboard" and o.peer == ("127.0.0.1", 47100) and o.listen[1] == 0
    assert e.max_datagram == 1232 and e.fragment_size == 1232 - 34 - 16
    assert not e.insecure and not o.insecure and e.key_file == "" and e.key_env == "PACED5G_TUNNEL_KEY"
    assert o.failsafe["timeout"] == 0.25 and o.unlock_rate == 10.0


def test_edge_and_onboard_topic_tables_are_mirror_images():
    e = TunnelConfig.from_dict(load_params("edge"))
    o = TunnelConfig.from_dict(load_params("onboard"))
    te = {t.id: (t.name, t.type, t.direction) for t in e.topics}
    to = {t.id: (t.name, t.type, t.direction) for t in o.topics}
    assert set(te) == set(to)
    flip = {"in": "out", "out": "in"}
    for i in te:
        assert te[i][:2] == to[i][:2]
        assert to[i][2] == flip[te[i][2]]
    assert topic_table_digest(e.topics, "edge") == topic_table_digest(o.topics, "onboard")
    # what docs/interfaces.md promises
    assert {t.name for t in e.topics if t.direction == "out"} == {"cmd_stamped"}
    assert {t.name for t in e.topics if t.direction == "in"} == {"uav/odometry", "obstacle/odometry", "cmd_old"}
    assert e.topic("uav/odometry").latest_only and not e.topic("cmd_old").latest_only
    assert not o.topic("cmd_old").subscribe


def test_digest_changes_with_any_disagreement():
    e = TunnelConfig.from_dict(load_params("edge"))
    base = topic_table_digest(e.topics, "edge")
    assert topic_table_digest(e.topics, "onboard") != base   # same table, swapped directions
    e.topics[1].type = "nav_msgs/Path"
    assert topic_table_digest(e.topics, "edge") != base


def with_(role, **over):
    d = load_params(role)
    d.update(over)
    return d


@pytest.mark.parametrize("d, words", [
    ({"role": "middle", "topics": []}, "role"),
    (with_("edge", topics=[]), "empty"),
    (with_("edge", colour="red"), "colour"),
    (with_("onboard", peer=""), "peer"),
    (with_("edge", replay_window=32), "replay_window"),
    (with_("edge", max_datagram=64), "max_datagram"),
    (with_("edge", insecure="yes"), "insecure"),
    (with_("edge", topics=[{"id": 1, "name": "a", "type": "std_msgs/String", "direction": "out"},
                           {"id": 1, "name": "b", "type": "std_msgs/String", "direction": "in"}]), "duplicate"),
    (with_("edge", topics=[{"id": 0, "name": "a", "type": "std_msgs/String", "direction": "out"}]), "id"),
    (with_("edge", topics=[{"id": 1, "name": "a", "type": "String", "direction": "out"}]), "type"),
    (with_("edge", topics=[{"id": 1, "name": "a", "type": "std_msgs/String", "direction": "up"}]), "direction"),
    (with_("edge", topics=[{"id": 1, "name": "a", "type": "std_msgs/String", "direction": "in", "x": 1}]), "x"),
    (with_("edge", topics=[{"id": 1, "name": "a", "type": "std_msgs/String", "direction": "in",
                            "direct_publish": "maybe"}]), "direct_publish"),
    (with_("onboard", loopback_topic="uav/odometry"), "loopback_topic"),
    (with_("onboard", command_topic="cmd_old"), "command_topic"),
    (with_("edge", link="drone a"), "link"),
    (with_("edge", link="x" * 65), "link"),
    (with_("edge", link="dr\u00f6hne"), "link"),
])
def test_invalid_settings_are_refused_with_a_reason(d, words):
    with pytest.raises(ValueError) as e:
        TunnelConfig.from_dict(d)
    assert words in str(e.value)


def test_parse_address():
    assert parse_address("127.0.0.1:47100") == ("127.0.0.1", 47100)
    assert parse_address("[::1]:5") == ("::1", 5)
    assert parse_address("edge.example:1") == ("edge.example", 1)
    for bad in ("nohost", ":5", "h:x", "h:70000"):
        with pytest.raises(ValueError):
            parse_address(bad)
