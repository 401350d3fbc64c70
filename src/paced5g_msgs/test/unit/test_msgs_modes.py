"""paced5g_msgs.modes mirrors the MODE_* constants of ControlStamped.msg, the one definition."""
import os
import re

from paced5g_msgs import modes

MSG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "msg", "ControlStamped.msg")


def _msg_constants(prefix="MODE_"):
    out = {}
    with open(MSG) as f:
        for line in f:
            m = re.match(r"\s*uint8\s+(%s[A-Z_]+)\s*=\s*(\d+)" % prefix, line)
            if m:
                out[m.group(1)] = int(m.group(2))
    return out


def test_every_mode_of_the_msg_is_mirrored_with_its_value():
    consts = _msg_constants()
    assert len(consts) >= 4
    mirrored = {k: getattr(modes, k) for k in dir(modes) if k.startswith("MODE_") and k != "MODE_NAMES"}
    assert mirrored == consts


def test_names_cover_every_mode_once():
    assert sorted(modes.MODE_NAMES) == sorted(_msg_constants().values())
    assert len(set(modes.MODE_NAMES.values())) == len(modes.MODE_NAMES)
    assert set(modes.SOLVED_MODES) == {modes.MODE_OPTIMAL, modes.MODE_UNCOMPENSATED}


def test_every_health_of_the_msg_is_mirrored_with_its_value():
    consts = _msg_constants("HEALTH_")
    assert len(consts) == 3
    mirrored = {k: getattr(modes, k) for k in dir(modes) if k.startswith("HEALTH_") and k != "HEALTH_NAMES"}
    assert mirrored == consts
    assert sorted(modes.HEALTH_NAMES) == sorted(consts.values())


def test_onboard_stamp_is_the_last_field():
    """The onboard tunnel patches the last 8 bytes of a looped-back command."""
    with open(MSG) as f:
        fields = [ln.split("#")[0].split() for ln in f if ln.split("#")[0].strip()]
    fields = [f for f in fields if "=" not in " ".join(f)]
    assert fields[-1] == ["time", "onboard_stamp"]
