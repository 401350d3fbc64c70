"""The recorded-topic registry (paced5g_sim.topics) and the docs that describe it agree."""
import os
import re

import pytest

from paced5g_sim import topics

DOC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "..", "docs", "interfaces.md")


def _documented(bag):
    with open(DOC) as f:
        text = f.read()
    section = text.split("## What the mission records", 1)[1].split("\n## ", 1)[0]
    item = re.search(r"- `%s\.bag`(.*?)(?=\n- |\Z)" % bag, section, re.S).group(1)
    return re.findall(r"`(/[\w/]+)`", item)


@pytest.mark.parametrize("graph", ["edge", "onboard"])
def test_docs_list_exactly_what_each_graph_records(graph):
    assert sorted(_documented(graph)) == sorted(topics.recorded(graph))


def test_registry_shape():
    names = [t.name for t in topics.RECORDED]
    assert len(names) == len(set(names)) >= 12
    assert all(t.edge or t.onboard for t in topics.RECORDED)
    assert set(topics.EDGE_ONLY).isdisjoint(topics.ONBOARD_ONLY)
    assert "/diagnostics" in topics.recorded("edge") and "/sim/ground_truth" in topics.recorded("onboard")
    with pytest.raises(ValueError):
        topics.recorded("cloud")
