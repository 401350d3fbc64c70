"""A stand-in for cflib's ``Crazyflie`` object at its boundary, recording every call (ROS-free).

cflib 0.1.27 (the pinned version, the last that installs on Python 3.8) no longer ships the
``debug://`` driver of older releases, and a driver below ``Crazyflie`` would have to answer the
TOC, parameter and log protocols before ``connected`` fires. The driver only uses the object's
surface (``paced5g_sim.cflib_link``), so the fake is that surface: the callers, ``open_link`` /
``close_link``, ``commander``, ``log.add_config``, ``platform.send_arming_request``. Each call is
appended to ``calls`` as ``(monotonic time, name, args)`` and, with ``record_path``, written as a
JSON line at once (``nodes/cflib_driver`` with ``uri: fake://...`` for tests and bench dry runs
without a radio). ``open_link`` reports ``connected`` at once (``connect=False``: never, to test the
not-yet-connected path).
"""
import json
import threading
import time

FAKE_SCHEME = "fake://"


class Caller:
    """cflib.utils.callbacks.Caller: add_callback / remove_callback / call."""

    def __init__(self):
        self.callbacks = []

    def add_callback(self, cb):
        if cb not in self.callbacks:
            self.callbacks.append(cb)

    def remove_callback(self, cb):
        self.callbacks.remove(cb)

    def call(self, *args):
        for cb in list(self.callbacks):
            cb(*args)


class FakeLogConfig:
    """cflib.crazyflie.log.LogConfig as far as the driver uses it."""

    def __init__(self, name, period_in_ms):
        self.name = name
        self.period_in_ms = period_in_ms
        self.variables = []
        self.data_received_cb = Caller()
        self.started = False

    def add_variable(self, name, fetch_as=None):
        self.variables.append((name, fetch_as))

    def start(self):
        self.started = True


class _Part:
    """A recording sub-object (commander, platform, log): every method call is one record."""

    def __init__(self, owner, prefix, methods):
        for m in methods:
            setattr(self, m, self._recorder(owner, "%s.%s" % (prefix, m)))

    @staticmethod
    def _recorder(owner, name):
        return lambda *args: owner.record(name, *args)


class FakeCrazyflie:
    def __init__(self, record_path=None, connect=True, toc=("pm.vbat",), clock=time.monotonic):
        self.connected = Caller()
        self.connection_failed = Caller()
        self.connection_lost = Caller()
        self.disconnected = Caller()
        self.link_quality_updated = Caller()
        self.calls = []
        self.log_configs = []
        self._connect = connect
        self._toc = set(toc)
        self._clock = clock
        self._file = open(record_path, "a") if record_path else None
        self._lock = threading.Lock()
        self.commander = _Part(self, "commander", ("send_setpoint", "send_stop_setpoint",
                                                   "send_notify_setpoint_stop"))
        self.platform = _Part(self, "platform", ("send_arming_request",))
        self.log = _Part(self, "log", ())
        self.log.add_config = self._add_config
        self.link_uri = None

    def record(self, name, *args):
        entry = (self._clock(), name, args)
        with self._lock:
            self.calls.append(entry)
            if self._file is not None:
                self._file.write(json.dumps({"t": entry[0], "call": name, "args": list(args)}) + "\n")
                self._file.flush()

    def open_link(self, uri):
        self.record("open_link", uri)
        self.link_uri = uri
        if self._connect:
            self.connected.call(uri)

    def close_link(self):
        self.record("close_link")
        uri, self.link_uri = self.link_uri, None
        if uri is not None:
            self.disconnected.call(uri)
        if self._file is not None:
            self._file.close()
            self._file = None

    def _add_config(self, lc):
        self.record("log.add_config", lc.name, lc.period_in_ms, [v for v, _ in lc.variables])
        missing = [v for v, _ in lc.variables if v not in self._toc]
        if missing:
            raise KeyError("Variable %s not in TOC" % missing[0])
        self.log_configs.append(lc)

    # ---- what a real Crazyflie would send back ------------------------------------------------
    def emit_log(self, data, timestamp=0):
        for lc in self.log_configs:
            if lc.started:
                lc.data_received_cb.call(timestamp, dict(data), lc)

    def named(self, name):
        """The recorded calls of one kind, [(t, args)]."""
        return [(t, args) for t, n, args in self.calls if n == name]
