"""The diagnostic_aggregator analyzer files: well formed, and every expected status is one a node publishes.

diagnostic_aggregator is not packaged for Debian 12, so the aggregator itself cannot run here; this
checks the files against the GenericAnalyzer / AnalyzerGroup parameters it documents (type, path,
and at least one matching rule), and the names against the nodes' sources.
"""
import os

import pytest
import yaml

SRC = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
FILES = {"edge": os.path.join(SRC, "paced5g_control", "config", "aggregator", "analyzers_edge.yaml"),
         "onboard": os.path.join(SRC, "paced5g_sim", "config", "aggregator", "analyzers_onboard.yaml")}
TYPES = {"diagnostic_aggregator/AnalyzerGroup", "diagnostic_aggregator/GenericAnalyzer"}
MATCHING = ("expected", "startswith", "contains", "name", "regex")
# who publishes each expected status, and the text of the name in that source
PUBLISHERS = {
    "mpc": ("paced5g_control/nodes/mpc", '"mpc"'),
    "optimizer": ("paced5g_control/nodes/optimizer", '"optimizer"'),
    "state_estimator": ("paced5g_control/nodes/state_estimator", '"state_estimator"'),
    "trajectory_generator": ("paced5g_control/nodes/trajectory_generator", '"trajectory_generator"'),
    "udp_tunnel_edge": ("paced5g_tunnel/nodes/udp_tunnel", '"udp_tunnel_%s" % self.cfg.role'),
    "udp_tunnel_onboard": ("paced5g_tunnel/nodes/udp_tunnel", '"udp_tunnel_%s" % self.cfg.role'),
}


def _generic(tree):
    """Every GenericAnalyzer of an analyzers mapping, groups followed: (key, params)."""
    for key, a in tree.items():
        assert isinstance(a, dict) and a.get("type") in TYPES and str(a.get("path", "")).strip(), (key, a)
        if a["type"].endswith("AnalyzerGroup"):
            yield from _generic(a["analyzers"])
        else:
            yield key, a


@pytest.mark.parametrize("graph", sorted(FILES))
def test_analyzer_files_are_well_formed(graph):
    with open(FILES[graph]) as f:
        data = yaml.safe_load(f)
    assert set(data) == {"pub_rate", "base_path", "analyzers"} and data["pub_rate"] > 0
    found = list(_generic(data["analyzers"]))
    assert len(found) >= 3
    for key, a in found:
        rules = [r for r in MATCHING if a.get(r)]
        assert rules, "%s matches nothing" % key
        assert all(isinstance(a[r], list) and all(isinstance(x, str) and x for x in a[r]) for r in rules), key
        assert a.get("timeout", 5.0) > 0


@pytest.mark.parametrize("graph", sorted(FILES))
def test_every_expected_status_is_published_by_a_node(graph):
    with open(FILES[graph]) as f:
        expected = [n for _, a in _generic(yaml.safe_load(f)["analyzers"]) for n in a.get("expected", [])]
    assert expected
    for name in expected:
        path, text = PUBLISHERS[name]
        with open(os.path.join(SRC, path)) as f:
            assert text in f.read(), "%s does not publish %s" % (path, name)
