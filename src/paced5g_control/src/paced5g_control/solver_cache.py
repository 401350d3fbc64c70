"""Compile CasADi-generated C code once and keep the shared library on disk (ROS-free).

Generating, compiling and loading is what makes a restarted optimizer pod ready in seconds:
the C file is generated (well under a second), its key is computed, and only a miss runs gcc
(tens of seconds for the N = 60 problem). The key is the SHA-256 of everything the library
depends on: the generated source, a description of the problem (every NMPC and model
parameter, the solver and its options), the CasADi version, the machine and the compiler
command. Change any of them and the key changes, so a stale library is never loaded.

Libraries are written to a temporary name and renamed into place, so two processes compiling
the same key at once both end up with a complete file.
"""
import ctypes
import hashlib
import json
import os
import platform
import subprocess
import tempfile
import time

CACHE_ENV = "PACED5G_SOLVER_CACHE"


def default_cache_dir():
    """$PACED5G_SOLVER_CACHE, else <workspace>/.paced5g/solver_cache, else ~/.cache/paced5g/solver_cache.

    The workspace is $PACED5G_ROOT (set by scripts/env.sh) or the first parent of this file
    holding a ``.paced5g`` directory or ``src/paced5g_control`` (a source checkout).
    """
    if os.environ.get(CACHE_ENV):
        return os.environ[CACHE_ENV]
    root = os.environ.get("PACED5G_ROOT")
    if not root:
        d = os.path.dirname(os.path.abspath(__file__))
        while os.path.dirname(d) != d:
            if os.path.isdir(os.path.join(d, ".paced5g")) or os.path.isdir(os.path.join(d, "src", "paced5g_control")):
                root = d
                break
            d = os.path.dirname(d)
    if root:
        return os.path.join(root, ".paced5g", "solver_cache")
    return os.path.join(os.path.expanduser("~"), ".cache", "paced5g", "solver_cache")


def _canonical(obj):
    """JSON text that is the same for equal descriptions (sorted keys, tuples as lists)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=repr)


class SolverCache:
    """A directory of compiled libraries named ``<name>-<key16>.so``."""

    def __init__(self, directory=None, compiler="gcc", flags=("-O1",), timeout=1800.0, keep=24):
        self.directory = os.path.abspath(directory or default_cache_dir())
        self.compiler = compiler
        self.flags = tuple(flags)
        self.timeout = float(timeout)
        self.keep = int(keep)
        self.hits = 0
        self.misses = 0
        self.compile_time = 0.0

    def key(self, source, description):
        """SHA-256 over the generated source, the problem description and the toolchain."""
        import casadi

        h = hashlib.sha256()
        for part in (source, _canonical(description), casadi.__version__, platform.machine(),
                     platform.system(), self.compiler, " ".join(self.flags)):
            h.update(part.encode("utf-8") if isinstance(part, str) else part)
            h.update(b"\0")
        return h.hexdigest()

    def library(self, name, generate, description, source=None):
        """Path of the compiled library for ``generate`` (a callable writing C to a path).

        ``source``: bytes that determine the generated C completely (e.g. the serialized CasADi
        functions and the code generator's options), keyed instead of the C itself so that a
        hit does not generate it (generating the N = 60 QP data takes ~1 s); None: the
        generated C is the key's source. Returns (path, key, hit). Raises RuntimeError when the
        compiler fails.
        """
        with tempfile.TemporaryDirectory(prefix="p5gen-") as tmp:   # a hit writes nothing in the cache
            c_file = os.path.join(tmp, name + ".c")
            if source is None:
                generate(c_file)
                with open(c_file, "rb") as f:
                    source = f.read()
                generate = None
            key = self.key(source, description)
            path = os.path.join(self.directory, "%s-%s.so" % (name, key[:16]))
            if os.path.exists(path):
                self.hits += 1
                try:
                    os.utime(path)      # most recently used (for pruning); a read-only cache is fine
                except OSError:
                    pass
                return path, key, True
            if generate is not None:
                generate(c_file)
            self.misses += 1
            t0 = time.monotonic()
            os.makedirs(self.directory, exist_ok=True)
            fd, out = tempfile.mkstemp(prefix=".%s-" % name, suffix=".so", dir=self.directory)
            os.close(fd)
            cmd = [self.compiler, "-shared", "-fPIC", *self.flags, c_file, "-o", out, "-lm"]
            try:
                subprocess.run(cmd, check=True, timeout=self.timeout, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
                os.replace(out, path)   # atomic: a concurrent loader sees no file or a whole one
            except (OSError, subprocess.SubprocessError) as e:
                if os.path.exists(out):
                    os.remove(out)
                detail = getattr(e, "stdout", b"") or b""
                raise RuntimeError("compiling %s failed: %s %s" % (name, e, detail.decode("utf-8", "replace")[-2000:])) from e
            self.compile_time += time.monotonic() - t0
        self._prune()
        return path, key, False

    def _prune(self):
        """Keep the ``keep`` most recently used libraries."""
        libs = [os.path.join(self.directory, f) for f in os.listdir(self.directory) if f.endswith(".so")]
        if len(libs) <= self.keep:
            return
        libs.sort(key=lambda p: os.path.getmtime(p), reverse=True)
        for p in libs[self.keep:]:
            try:
                os.remove(p)
            except OSError:
                pass



class NativeFunction:
    """A CasADi-generated C function of a compiled library, called through ctypes on fixed
    numpy buffers: no conversion to and from CasADi's DM per call (``ca.external`` converts
    every input and output). ``inputs``/``outputs`` are float64 arrays the caller fills and
    reads; they must stay the same objects (their addresses are bound once)."""

    def __init__(self, path, name, inputs, outputs):
        lib = ctypes.CDLL(path)
        self._keep = [lib, inputs, outputs]
        ci = ctypes.c_longlong     # casadi_int
        sz = [ci() for _ in range(4)]
        getattr(lib, name + "_work")(*(ctypes.byref(v) for v in sz))
        n_arg, n_res, n_iw, n_w = (max(1, int(v.value)) for v in sz)
        dbl = ctypes.POINTER(ctypes.c_double)
        for a in list(inputs) + list(outputs):
            if a.dtype != float or not a.flags["C_CONTIGUOUS"]:
                raise ValueError("native function buffers must be contiguous float64 arrays")
        self._arg = (dbl * max(n_arg, len(inputs)))(*(a.ctypes.data_as(dbl) for a in inputs))
        self._res = (dbl * max(n_res, len(outputs)))(*(a.ctypes.data_as(dbl) for a in outputs))
        self._iw = (ci * n_iw)()
        self._w = (ctypes.c_double * n_w)()
        self._f = getattr(lib, name)
        self._f.restype = ctypes.c_int

    def __call__(self):
        """Evaluate into the output buffers; a non-zero return of the generated code raises."""
        if self._f(self._arg, self._res, self._iw, self._w, 0):
            raise RuntimeError("generated function failed")
