"""Fixtures for the tunnel tests (helpers in tunnel_testlib.py)."""
import pytest
from tunnel_syncworld import SyncWorld
from tunnel_testlib import Collector, Pair, Relay, make_config, wait_until

from paced5g_tunnel import keyfile
from paced5g_tunnel.endpoint import Endpoint


@pytest.fixture
def key():
    return keyfile.generate_key()


@pytest.fixture
def make_pair(key):
    """make_pair(edge={...}, onboard={...}, relay=True, handshake=True, ...) -> Pair (started)."""
    made = []

    def make(edge=None, onboard=None, relay=True, handshake=True, edge_key=None, onboard_key=None,
             codecs=lambda cfg: {}):
        """``codecs(cfg)`` -> {topic id: codec} for each endpoint (may fill the topics' md5)."""
        got_e, got_o = Collector(), Collector()
        ecfg = make_config("edge", **dict({"listen": "127.0.0.1:0"}, **(edge or {})))
        ep_e = Endpoint(ecfg, edge_key or key, handler=got_e, codecs=codecs(ecfg)).start()
        rl = Relay(ep_e.address) if relay else None
        peer = rl.address if rl else ep_e.address
        ocfg = make_config("onboard", **dict({"peer": "127.0.0.1:%d" % peer[1], "listen": "127.0.0.1:0"},
                                             **(onboard or {})))
        ep_o = Endpoint(ocfg, onboard_key or key, handler=got_o, codecs=codecs(ocfg)).start()
        p = Pair(ep_e, ep_o, rl, got_e, got_o)
        made.append(p)
        if handshake:
            assert wait_until(p.confirmed, 5.0), "handshake did not complete"
        return p

    yield make
    for p in made:
        p.close()


@pytest.fixture
def worlds(key):
    """worlds(**kw) -> tunnel_syncworld.SyncWorld (both endpoints on one simulated clock), closed after the test."""
    made = []

    def make(**kw):
        w = SyncWorld(key, **kw)
        made.append(w)
        return w

    yield make
    for w in made:
        w.close()
