"""Typed dataclass construction from a YAML mapping, with unknown keys as errors (ROS-free)."""
import dataclasses


def from_mapping(cls, d, section):
    """``cls(**d)`` with each value cast like the field's default: a float, an int, or a tuple of
    floats of the default's length. Unknown keys and wrong lengths raise ValueError."""
    d = dict(d or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(d) - set(fields)
    if unknown:
        raise ValueError("%s: unknown parameter(s) %s" % (section, sorted(unknown)))
    kw = {}
    for k, v in d.items():
        default = fields[k].default
        if isinstance(default, tuple):
            v = tuple(float(x) for x in v)
            if len(v) != len(default):
                raise ValueError("%s.%s needs %d entries, got %d" % (section, k, len(default), len(v)))
        elif isinstance(default, int) and not isinstance(default, bool):
            v = int(v)
        else:
            v = float(v)
        kw[k] = v
    return cls(**kw)
