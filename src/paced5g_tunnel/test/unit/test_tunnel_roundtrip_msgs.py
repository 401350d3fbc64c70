"""Every message type of the graph through the tunnel over real loopback sockets, with genpy
(ROS) serialization: filled with random values, fragmented where large, equal on arrival."""
import random

import pytest
from tunnel_testlib import load_params, wait_until

genpy = pytest.importorskip("genpy")
pytest.importorskip("nav_msgs.msg")
pytest.importorskip("paced5g_msgs.msg")

from paced5g_tunnel import rosio  # noqa: E402

UP = ["nav_msgs/Odometry", "geometry_msgs/Twist", "paced5g_msgs/ControlStamped", "paced5g_msgs/DelayEstimate",
      "paced5g_msgs/LinkStats", "paced5g_msgs/PredictedState", "paced5g_msgs/SimGroundTruth",
      "paced5g_msgs/TopicStats", "paced5g_msgs/TunnelStats"]
DOWN = ["paced5g_msgs/ReferenceHorizon", "paced5g_msgs/ReferencePoint", "paced5g_msgs/MpcDiagnostics"]
PRIMITIVE = {
    "float64": lambda r: r.uniform(-1e3, 1e3), "float32": lambda r: float(r.randint(-100, 100)) / 4,
    "uint64": lambda r: r.getrandbits(64), "uint32": lambda r: r.getrandbits(32), "uint8": lambda r: r.getrandbits(8),
    "int32": lambda r: r.randint(-2 ** 31, 2 ** 31 - 1), "bool": lambda r: r.random() < 0.5,
    "string": lambda r: "".join(r.choice("abcxyz/_ ÅÖ") for _ in range(r.randint(0, 12))),
    "time": lambda r: genpy.Time(r.getrandbits(31), r.randint(0, 999999999)),
    "duration": lambda r: genpy.Duration(r.randint(-2 ** 30, 2 ** 30), r.randint(0, 999999999)),
}


def value(base, rng, n_array):
    if base in PRIMITIVE:
        return PRIMITIVE[base](rng)
    return fill(rosio.message_class("std_msgs/Header" if base == "Header" else base)(), rng, n_array)


def fill(msg, rng, n_array):
    """Random values in every field (arrays of ``n_array`` elements), recursively."""
    for name, typ in zip(msg.__slots__, msg._slot_types):
        if "[" in typ:
            base, fixed = typ[:typ.index("[")], typ[typ.index("[") + 1:-1]
            setattr(msg, name, [value(base, rng, n_array) for _ in range(int(fixed) if fixed else n_array)])
        else:
            setattr(msg, name, value(typ, rng, n_array))
    return msg


def topic_tables():
    """Both endpoints' tables: the shipped four topics, plus one per type (up or down)."""
    extra = [(10 + i, t, "up") for i, t in enumerate(UP)] + [(30 + i, t, "down") for i, t in enumerate(DOWN)]
    tables = {}
    for role in ("edge", "onboard"):
        topics = list(load_params(role)["topics"])
        for tid, typ, flow in extra:
            out = (flow == "down") == (role == "edge")
            topics.append({"id": tid, "name": "rt/%d" % tid, "type": typ, "direction": "out" if out else "in"})
        tables[role] = topics
    return tables, extra


@pytest.fixture
def ros_pair(make_pair):
    tables, extra = topic_tables()
    big = {"max_message": 1 << 20, "reassembly_max_bytes": 4 << 20}   # TunnelStats of 61 x 61 entries: ~90 kB
    p = make_pair(edge=dict(big, topics=tables["edge"]), onboard=dict(big, topics=tables["onboard"]),
                  codecs=lambda cfg: rosio.codecs_for(cfg.topics))
    return p, extra


@pytest.mark.parametrize("n_array", [0, 3, 61])
def test_every_message_type_round_trips(ros_pair, n_array):
    p, extra = ros_pair
    rng = random.Random(n_array)
    sent = {}
    frags = 0
    for tid, typ, flow in extra:
        msg = fill(rosio.message_class(typ)(), rng, n_array)
        payload = rosio.GenpyCodec(type(msg)).encode(msg)
        frags += len(payload) > p.edge.cfg.fragment_size
        sender = p.onboard if flow == "up" else p.edge
        assert sender.send(tid, payload)
        sent[tid] = msg
    n_up = sum(1 for _, _, f in extra if f == "up")
    assert p.got_edge.wait_for(n_up) and p.got_onboard.wait_for(len(extra) - n_up)
    got = {}
    for items in (p.got_edge.items, p.got_onboard.items):
        for name, obj, _, _ in items:
            got[int(name.split("/")[1])] = obj
    assert set(got) == set(sent)
    for tid, msg in sent.items():
        assert got[tid] == msg, tid
    if n_array == 61:
        assert frags >= 3          # ReferenceHorizon, MpcDiagnostics, LinkStats... were fragmented


def test_the_shipped_topics_round_trip_and_truncations_are_counted(ros_pair):
    p, _ = ros_pair
    rng = random.Random(1)
    odom = fill(rosio.message_class("nav_msgs/Odometry")(), rng, 36)
    cmd = fill(rosio.message_class("paced5g_msgs/ControlStamped")(), rng, 0)
    bo = rosio.GenpyCodec(type(odom)).encode(odom)
    bc = rosio.GenpyCodec(type(cmd)).encode(cmd)
    assert p.onboard.send(2, bo) and p.onboard.send(4, bc) and p.edge.send(1, bc)
    assert p.got_edge.wait_for(2) and p.got_onboard.wait_for(1)
    assert [o for _, o, _, _ in p.got_edge.items] == [odom, cmd] and p.got_onboard.items[0][1] == cmd
    # every truncation of an authentic command is refused at decoding, none is published
    for n in range(len(bc)):
        p.onboard.send(4, bc[:n])
    assert wait_until(lambda: p.edge.stats.topics[4].drops["decode"] == len(bc))
