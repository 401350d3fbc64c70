"""The link emulator's true mean delays from its counters (link.json), for comparing tau_hat.

link.json is read as loosely as it is written: ``profile`` and, per direction ("down", "up"),
``delay_mean`` [s] (or ``delay_mean_ms``), found at any depth, as a dict keyed by direction
or as entries carrying a ``direction`` field; an optional top-level ``closed_loop_mean`` [s]
overrides down + up.
"""
from __future__ import annotations


def _mean_of(d):
    if "delay_mean" in d:
        return float(d["delay_mean"])
    if "delay_mean_ms" in d:
        return 1e-3 * float(d["delay_mean_ms"])
    return None


def _walk(node, out, key=None):
    """Fill ``out``'s "down"/"up" (first found wins) and a nested "profile" from a JSON tree."""
    if isinstance(node, dict):
        direction = node.get("direction", key)
        m = _mean_of(node)
        if direction in ("down", "up") and m is not None and out[direction] is None:
            out[direction] = m
            if out["profile"] is None:
                out["profile"] = node.get("profile")
        for k, v in node.items():
            _walk(v, out, k)
    elif isinstance(node, list):
        for v in node:
            _walk(v, out, key)


def link_delays(link):
    """{"profile", "down", "up", "closed_loop"} mean delays [s] from a link.json document."""
    out = {"profile": None, "down": None, "up": None, "closed_loop": None}
    if not isinstance(link, dict):
        return out
    out["profile"] = link.get("profile")
    _walk(link, out)
    if "closed_loop_mean" in link:
        out["closed_loop"] = float(link["closed_loop_mean"])
    elif out["down"] is not None and out["up"] is not None:
        out["closed_loop"] = out["down"] + out["up"]
    return out
