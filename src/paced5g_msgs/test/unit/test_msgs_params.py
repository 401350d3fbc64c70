"""The typed parameter loader every package uses (paced5g_msgs.params)."""
import dataclasses
import math

import pytest

from paced5g_msgs.params import Params, from_mapping


@dataclasses.dataclass
class Inner(Params):
    SECTION = "inner"
    gain: float = 1.0

    def check(self):
        if self.gain <= 0:
            raise ValueError("inner.gain must be positive")


@dataclasses.dataclass
class Outer(Params):
    SECTION = "outer"
    rate: float = 30.0
    count: int = 3
    enabled: bool = True
    name: str = "a"
    vec: tuple = (1.0, 2.0, 3.0)
    limit: float = math.inf
    options: dict = dataclasses.field(default_factory=dict)
    inner: Inner = dataclasses.field(default_factory=Inner)


def test_casts_like_the_defaults():
    p = Outer.from_dict({"rate": 10, "count": 4.0, "vec": [0, 1, 2], "inner": {"gain": 2}, "options": {"k": [1]}})
    assert p.rate == 10.0 and isinstance(p.rate, float)
    assert p.count == 4 and isinstance(p.count, int)
    assert p.vec == (0.0, 1.0, 2.0)
    assert p.inner.gain == 2.0
    assert p.options == {"k": [1]}


def test_a_quoted_scalar_is_read_as_its_value():
    p = Outer.from_dict({"rate": "0.3", "count": "4", "enabled": "false"})
    assert p.rate == 0.3 and p.count == 4 and isinstance(p.count, int) and p.enabled is False
    assert Outer.from_dict({"enabled": "True"}).enabled is True
    with pytest.raises(ValueError, match="whole number"):
        Outer.from_dict({"count": "4.5"})
    with pytest.raises(ValueError, match="true or false"):
        Outer.from_dict({"enabled": "yes"})


@pytest.mark.parametrize("bad, word", [({"options": ["a"]}, "must be a mapping"),
                                       ({"options": "k=1"}, "must be a mapping")])
def test_a_mapping_field_takes_only_a_mapping(bad, word):
    with pytest.raises(ValueError, match=word):
        Outer.from_dict(bad)


@dataclasses.dataclass
class Flags(Params):
    SECTION = "flags"
    flags: list = dataclasses.field(default_factory=lambda: ["-O1"])


def test_a_list_field_refuses_a_string():
    assert Flags.from_dict({"flags": ["-O2", "-g"]}).flags == ["-O2", "-g"]
    with pytest.raises(ValueError, match="flags.flags must be a list"):
        Flags.from_dict({"flags": "-O2"})


def test_empty_and_none_give_defaults():
    assert Outer.from_dict(None) == Outer() == Outer.from_dict({})


@pytest.mark.parametrize("bad, word", [
    ({"rat": 1.0}, "unknown parameter(s) rat"),
    ({"count": 2.5}, "whole number"),
    ({"enabled": 1}, "true or false"),
    ({"rate": "fast"}, "must be a number"),
    ({"rate": float("nan")}, "finite"),
    ({"vec": [1.0, 2.0]}, "needs 3 entries"),
    ({"name": 3}, "string"),
    ({"inner": {"gain": -1.0}}, "inner.gain must be positive"),
    ({"inner": {"gian": 1.0}}, "outer.inner: unknown parameter(s) gian"),
])
def test_bad_values_name_the_key(bad, word):
    with pytest.raises(ValueError) as e:
        Outer.from_dict(bad)
    assert word in str(e.value)


def test_an_infinite_default_accepts_infinity():
    assert Outer.from_dict({"limit": float("inf")}).limit == math.inf


def test_not_a_mapping():
    with pytest.raises(ValueError, match="must be a mapping"):
        from_mapping(Outer, [1, 2], "outer")
