"""HPIPM's OCP QP solver called directly (ctypes), its set-up made once (ROS-free).

CasADi's ``conic("hpipm")`` rebuilds HPIPM's dimensions, QP, solution, options and IPM
workspace (five allocations and a workspace set-up) on every call, projects the sparse H and
A into per-stage blocks, treats every variable as box-bounded (infinite bounds as 1e8) and
keeps the fixed initial state as a box with lb = ub. Here all of that is created once for the
problem's stage structure; a call only packs the per-stage blocks it is handed (one
``d_ocp_qp_set_all`` from persistent buffers), runs the IPM and unpacks the solution, so a
solve is three foreign calls around the interior point iterations themselves.

The library is the one CasADi's wheel ships (``libhpipm.so`` next to CasADi's own), so this
adds no dependency. :class:`OcpQp` is generic in the stage dimensions; the block layout it
reads is :class:`StageLayout`'s.
"""
import ctypes
import os

import numpy as np

# HPIPM's enum hpipm_mode
MODES = {"speed_abs": 0, "speed": 1, "balance": 2, "robust": 3}
# option -> (d_ocp_qp_ipm_arg_set_<name>, C type); CasADi's names (res_*_max) are aliases, so
# that config/optimizer.yaml keeps its keys. HPIPM's generic setter exits the process on an
# unknown name, hence this closed list.
OPTIONS = {"iter_max": ("iter_max", ctypes.c_int), "alpha_min": ("alpha_min", ctypes.c_double),
           "mu0": ("mu0", ctypes.c_double), "tol_stat": ("tol_stat", ctypes.c_double),
           "tol_eq": ("tol_eq", ctypes.c_double), "tol_ineq": ("tol_ineq", ctypes.c_double),
           "tol_comp": ("tol_comp", ctypes.c_double), "tol_dual_gap": ("tol_dual_gap", ctypes.c_double),
           "res_g_max": ("tol_stat", ctypes.c_double), "res_b_max": ("tol_eq", ctypes.c_double),
           "res_d_max": ("tol_ineq", ctypes.c_double), "res_m_max": ("tol_comp", ctypes.c_double),
           "reg_prim": ("reg_prim", ctypes.c_double), "warm_start": ("warm_start", ctypes.c_int),
           "pred_corr": ("pred_corr", ctypes.c_int), "cond_pred_corr": ("cond_pred_corr", ctypes.c_int),
           "ric_alg": ("ric_alg", ctypes.c_int), "comp_res_exit": ("comp_res_exit", ctypes.c_int),
           "comp_res_pred": ("comp_res_pred", ctypes.c_int), "lam_min": ("lam_min", ctypes.c_double),
           "t_min": ("t_min", ctypes.c_double), "tau_min": ("tau_min", ctypes.c_double),
           "split_step": ("split_step", ctypes.c_int), "var_init_scheme": ("var_init_scheme", ctypes.c_int),
           "t0_init": ("t0_init", ctypes.c_int), "update_fact_exit": ("update_fact_exit", ctypes.c_int)}
STATUS = {0: "success", 1: "max_iter", 2: "min_step", 3: "nan_sol", 4: "inconsistent_eq"}
BIG = 1.0e8    # what a masked (absent) bound is set to; HPIPM ignores it, the value only stays finite

_LIB = None


def library():
    """HPIPM from CasADi's wheel (loaded once)."""
    global _LIB
    if _LIB is None:
        import casadi

        _LIB = ctypes.CDLL(os.path.join(os.path.dirname(casadi.__file__), "libhpipm.so"))
        for name in ("d_ocp_qp_dim_strsize", "d_ocp_qp_strsize", "d_ocp_qp_sol_strsize", "d_ocp_qp_ipm_arg_strsize",
                     "d_ocp_qp_ipm_ws_strsize", "d_ocp_qp_dim_memsize", "d_ocp_qp_memsize", "d_ocp_qp_sol_memsize",
                     "d_ocp_qp_ipm_arg_memsize", "d_ocp_qp_ipm_ws_memsize"):
            getattr(_LIB, name).restype = ctypes.c_size_t
    return _LIB


def _ptrs(arrays, ctype=ctypes.c_double):
    """A C array of pointers to the data of ``arrays`` (numpy, kept alive by the caller)."""
    out = (ctypes.POINTER(ctype) * len(arrays))()
    for i, a in enumerate(arrays):
        out[i] = a.ctypes.data_as(ctypes.POINTER(ctype))
    return out


class StageLayout:
    """Where each stage's blocks sit in one flat float64 buffer (column-major blocks).

    Stage k = 0..N has nx[k] states, nu[k] inputs, ng[k] general constraints, all inputs
    box-bounded (nbu = nu) and no state bounds. Per stage k < N: B (nx[k+1] x nu), A (nx[k+1] x
    nx[k]), b, then for every k: R, S (nu x nx), Q, r, q, D (ng x nu), C (ng x nx), lg, ug,
    lbu, ubu. ``blocks[k][name]`` is the (offset, rows, cols) of a block.
    """

    FIELDS = ("B", "A", "b", "R", "S", "Q", "r", "q", "D", "C", "lg", "ug", "lbu", "ubu")

    def __init__(self, nx, nu, ng):
        self.nx, self.nu, self.ng = (np.asarray(v, dtype=np.int32) for v in (nx, nu, ng))
        self.N = N = len(nx) - 1
        if not (len(nu) == len(ng) == N + 1):
            raise ValueError("nx, nu, ng need N + 1 entries each")
        self.blocks = []
        off = 0
        for k in range(N + 1):
            nxk, nuk, ngk = int(self.nx[k]), int(self.nu[k]), int(self.ng[k])
            nx1 = int(self.nx[k + 1]) if k < N else 0
            shapes = {"B": (nx1, nuk), "A": (nx1, nxk), "b": (nx1, 1), "R": (nuk, nuk), "S": (nuk, nxk),
                      "Q": (nxk, nxk), "r": (nuk, 1), "q": (nxk, 1), "D": (ngk, nuk), "C": (ngk, nxk),
                      "lg": (ngk, 1), "ug": (ngk, 1), "lbu": (nuk, 1), "ubu": (nuk, 1)}
            blk = {}
            for f in self.FIELDS:
                r, c = shapes[f]
                blk[f] = (off, r, c)
                off += r * c
            self.blocks.append(blk)
        self.size = off

    def index(self, field):
        """Flat indices of ``field`` over all stages, in stage order."""
        return np.concatenate([np.arange(o, o + r * c) for o, r, c in (b[field] for b in self.blocks)]).astype(np.intp)

    def view(self, buf, k, field):
        """Stage k's block of ``field`` as a (rows, cols) view of ``buf`` (column-major)."""
        o, r, c = self.blocks[k][field]
        return buf[o:o + r * c].reshape((c, r)).T


class OcpQp:
    """One HPIPM OCP QP of fixed dimensions with its workspace, solved in place.

    Fill :attr:`data` (laid out by ``layout``) and call :meth:`solve`; the solution is then in
    :attr:`u` (per stage, concatenated) and :attr:`x`. ``lg_mask``/``ug_mask``/``lbu_mask``/
    ``ubu_mask`` (flat over the stages, 1 = bound present) say which bounds exist; absent ones
    are not part of the IPM at all.
    """

    def __init__(self, layout, options=None, masks=None):
        lib = self._lib = library()
        self.layout = L = layout
        N = L.N
        self.data = np.zeros(L.size)
        i32 = ctypes.c_int
        nx, nu, ng = L.nx.copy(), L.nu.copy(), L.ng.copy()
        nbx, nbu, ns = np.zeros(N + 1, np.int32), nu.copy(), np.zeros(N + 1, np.int32)
        self._dims = (nx, nu, nbx, nbu, ng, ns)
        P = lambda a: a.ctypes.data_as(ctypes.POINTER(i32))  # noqa: E731

        def alloc(strsize, memsize, *args):
            s = ctypes.create_string_buffer(int(strsize()))
            m = ctypes.create_string_buffer(int(memsize(*args)) + 64)
            self._keep += [s, m]
            return s, m

        self._keep = []
        self._dim, mem = alloc(lib.d_ocp_qp_dim_strsize, lib.d_ocp_qp_dim_memsize, N)
        lib.d_ocp_qp_dim_create(N, self._dim, mem)
        lib.d_ocp_qp_dim_set_all(P(nx), P(nu), P(nbx), P(nbu), P(ng), P(ns), self._dim)
        self._qp, mem = alloc(lib.d_ocp_qp_strsize, lib.d_ocp_qp_memsize, self._dim)
        lib.d_ocp_qp_create(self._dim, self._qp, mem)
        self._sol, mem = alloc(lib.d_ocp_qp_sol_strsize, lib.d_ocp_qp_sol_memsize, self._dim)
        lib.d_ocp_qp_sol_create(self._dim, self._sol, mem)
        self._arg, mem = alloc(lib.d_ocp_qp_ipm_arg_strsize, lib.d_ocp_qp_ipm_arg_memsize, self._dim)
        lib.d_ocp_qp_ipm_arg_create(self._dim, self._arg, mem)
        self._set_options(dict(options or {}))
        self._ws, mem = alloc(lib.d_ocp_qp_ipm_ws_strsize, lib.d_ocp_qp_ipm_ws_memsize, self._dim, self._arg)
        lib.d_ocp_qp_ipm_ws_create(self._dim, self._arg, self._ws, mem)

        self._set_args = self._set_all_args()
        # solution buffers (every field d_ocp_qp_sol_get_all writes)
        self.u = np.zeros(int(nu.sum()))
        self.x = np.zeros(int(nx.sum()))
        self._uk = np.split(self.u, np.cumsum(nu)[:-1])
        self._xk = np.split(self.x, np.cumsum(nx)[:-1])
        nb = nbu + nbx
        pi = [np.zeros(max(1, int(nx[k + 1]) if k < N else 1)) for k in range(N + 1)]
        lam = [[np.zeros(max(1, int(n))) for n in v] for v in (nb, nb, ng, ng, ns, ns)]
        self._keep += [pi, lam]
        self._get_args = (self._sol, _ptrs(self._uk), _ptrs(self._xk), _ptrs(lam[4]), _ptrs(lam[5]), _ptrs(pi),
                          *(_ptrs(v) for v in lam))
        self._apply_masks(masks or {})
        self._status, self._iter = i32(), i32()

    # -- set-up ---------------------------------------------------------------------------------
    def _set_options(self, options):
        lib = self._lib
        mode = options.pop("mode", "speed_abs")
        if mode not in MODES:
            raise ValueError("hpipm mode must be one of %s, got %r" % (sorted(MODES), mode))
        lib.d_ocp_qp_ipm_arg_set_default(MODES[mode], self._arg)
        for key, value in options.items():
            if key not in OPTIONS:
                raise ValueError("unknown hpipm option %r (known: %s)" % (key, ", ".join(sorted(OPTIONS))))
            name, ctype = OPTIONS[key]
            v = ctype(int(value) if ctype is ctypes.c_int else float(value))
            getattr(lib, "d_ocp_qp_ipm_arg_set_" + name)(ctypes.byref(v), self._arg)

    def _set_all_args(self):
        """d_ocp_qp_set_all's arguments: pointer tables into the persistent :attr:`data`."""
        L, N, d = self.layout, self.layout.N, self.data
        base = d.ctypes.data
        dbl = ctypes.POINTER(ctypes.c_double)

        def table(field):
            t = (dbl * (N + 1))()
            for k in range(N + 1):
                t[k] = ctypes.cast(base + 8 * L.blocks[k][field][0], dbl)
            return t

        nx, nu, nbx, nbu, ng, ns = self._dims
        idxbu = [np.arange(max(1, int(n)), dtype=np.int32) for n in nbu]
        idxbx = [np.zeros(1, np.int32) for _ in range(N + 1)]
        idxs = [np.zeros(1, np.int32) for _ in range(N + 1)]
        idxs_rev = [np.full(max(1, int(nbu[k] + nbx[k] + ng[k])), -1, np.int32) for k in range(N + 1)]
        empty = [np.zeros(1) for _ in range(N + 1)]
        self._keep += [idxbu, idxbx, idxs, idxs_rev, empty]
        i32 = ctypes.c_int
        E = _ptrs(empty)
        return (table("A"), table("B"), table("b"), table("Q"), table("S"), table("R"), table("q"), table("r"),
                _ptrs(idxbx, i32), E, E, _ptrs(idxbu, i32), table("lbu"), table("ubu"), table("C"), table("D"),
                table("lg"), table("ug"), E, E, E, E, _ptrs(idxs, i32), _ptrs(idxs_rev, i32), E, E, self._qp)

    def _apply_masks(self, masks):
        """Absent bounds (mask 0) leave the IPM; d_ocp_qp_set_all keeps the masks it finds."""
        lib, L = self._lib, self.layout
        per = {"lbu": L.nu, "ubu": L.nu, "lg": L.ng, "ug": L.ng}
        self.masks = {}
        for field, sizes in per.items():
            m = np.asarray(masks.get(field, np.ones(int(sizes.sum()))), dtype=float).reshape(-1)
            if m.size != int(sizes.sum()):
                raise ValueError("mask %s needs %d entries, got %d" % (field, int(sizes.sum()), m.size))
            self.masks[field] = m
            setter = getattr(lib, "d_ocp_qp_set_%s_mask" % field)
            for k, part in enumerate(np.split(m, np.cumsum(sizes)[:-1])):
                if part.size:
                    buf = np.ascontiguousarray(part)
                    setter(k, buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), self._qp)

    def set_mask(self, field, mask):
        """A new mask of ``field`` (flat over the stages); only the stages that change are set."""
        sizes = {"lbu": self.layout.nu, "ubu": self.layout.nu, "lg": self.layout.ng, "ug": self.layout.ng}[field]
        m = np.asarray(mask, dtype=float).reshape(-1)
        if m.size != int(sizes.sum()):
            raise ValueError("mask %s needs %d entries, got %d" % (field, int(sizes.sum()), m.size))
        setter = getattr(self._lib, "d_ocp_qp_set_%s_mask" % field)
        cuts = np.cumsum(sizes)[:-1]
        for k, (new, old) in enumerate(zip(np.split(m, cuts), np.split(self.masks[field], cuts))):
            if new.size and not np.array_equal(new, old):
                buf = np.ascontiguousarray(new)
                setter(k, buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), self._qp)
        self.masks[field] = m.copy()

    # -- per call -------------------------------------------------------------------------------
    def solve(self):
        """Pack :attr:`data`, run the IPM, unpack u and x. Returns (status code, iterations)."""
        lib = self._lib
        lib.d_ocp_qp_set_all(*self._set_args)
        lib.d_ocp_qp_ipm_solve(self._qp, self._sol, self._arg, self._ws)
        lib.d_ocp_qp_sol_get_all(*self._get_args)
        lib.d_ocp_qp_ipm_get_status(self._ws, ctypes.byref(self._status))
        lib.d_ocp_qp_ipm_get_iter(self._ws, ctypes.byref(self._iter))
        return self._status.value, self._iter.value
