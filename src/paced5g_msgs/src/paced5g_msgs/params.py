"""The one way a YAML parameter mapping becomes a typed, checked dataclass (ROS-free).

Every package's parameter sets derive from :class:`Params` (or call :func:`from_mapping`): an
unknown key is an error naming the section (a typo never falls back to a default silently),
each value is cast like its field's default, and ``check()`` validates ranges after the cast.

Casting by the field's default: bool stays bool (no 0/1 guessing), int must be integral, float
must be finite unless the default is not; a quoted scalar as ``rosparam set`` stores it ("0.3",
"true") is read as its value. str is str, a tuple of numbers keeps its length
(unless the default is empty), a nested :class:`Params` is built from its own mapping, a
list or dict field takes a list or a mapping (copied), and a field without a default takes
anything.
"""
import copy
import dataclasses
import math
import numbers


def _field_default(f):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _from_string(value, default):
    """A quoted scalar as ``rosparam set`` stores it: "0.3" for a number, "true"/"false" for a
    bool; anything else unchanged (the cast then says what is wrong)."""
    if not isinstance(value, str):
        return value
    if isinstance(default, bool):
        return {"true": True, "false": False}.get(value.strip().lower(), value)
    try:
        return float(value)
    except ValueError:
        return value


def _cast(value, default, where):
    if isinstance(default, numbers.Real):   # bool is one too
        value = _from_string(value, default)
    if isinstance(default, Params):
        return type(default).from_dict(value, where)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError("%s must be true or false, got %r" % (where, value))
        return value
    if isinstance(default, numbers.Integral):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or value != int(value):
            raise ValueError("%s must be a whole number, got %r" % (where, value))
        return int(value)
    if isinstance(default, numbers.Real):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ValueError("%s must be a number, got %r" % (where, value))
        v = float(value)
        if math.isfinite(float(default)) and not math.isfinite(v):
            raise ValueError("%s must be finite, got %r" % (where, value))
        return v
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ValueError("%s must be a string, got %r" % (where, value))
        return value
    if isinstance(default, tuple):
        try:
            v = tuple(float(x) for x in value)
        except (TypeError, ValueError):
            raise ValueError("%s must be a list of numbers, got %r" % (where, value)) from None
        if default and len(v) != len(default):
            raise ValueError("%s needs %d entries, got %d" % (where, len(default), len(v)))
        if not all(math.isfinite(x) for x in v):
            raise ValueError("%s must be finite, got %r" % (where, value))
        return v
    if isinstance(default, (list, dict)) and not isinstance(value, type(default)):
        raise ValueError("%s must be a %s, got %r" % (where, "list" if isinstance(default, list) else "mapping",
                                                       value))
    return copy.deepcopy(value)


def from_mapping(cls, d, section):
    """``cls(**d)``, each value cast like the field's default; unknown keys raise ValueError."""
    if d is None:
        d = {}
    if not isinstance(d, dict):
        raise ValueError("%s must be a mapping, got %r" % (section, d))
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(d) - set(fields))
    if unknown:
        raise ValueError("%s: unknown parameter(s) %s" % (section, ", ".join(map(str, unknown))))
    kw = {}
    for k, v in d.items():
        default = _field_default(fields[k])
        kw[k] = v if default is dataclasses.MISSING else _cast(v, default, "%s.%s" % (section, k))
    return cls(**kw)


@dataclasses.dataclass
class Params:
    """Base of every typed parameter set: ``from_dict`` builds and checks one."""

    SECTION = "params"

    @classmethod
    def from_dict(cls, d=None, section=None):
        p = from_mapping(cls, d, section or cls.SECTION)
        p.check()
        return p

    def check(self):
        """Raise ValueError when a value is out of range (after the cast); override per set."""

    def to_dict(self):
        return dataclasses.asdict(self)
