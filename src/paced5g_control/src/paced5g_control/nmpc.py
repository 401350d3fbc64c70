"""The paper's NMPC (eqs. 14-19) as a CasADi NLP, solver-independent (ROS-free).

State x = [p (3), v (3), phi, theta] and input u = [F, phi_d, theta_d] as in model.py. Cost
(eq. 17), for j = 0..N on states and j = 0..N-1 on inputs:

    J = sum_j (x^d_j - x_j)' Q_x (x^d_j - x_j)                 state error
      + sum_j (u_j - u_{j-1})' Q_du (u_j - u_{j-1})            input rate, u_{-1} = last applied
      + sum_j (u_j - u^r_j)' Q_u (u_j - u^r_j)                 input around hover
      + sum_j (w_1 s_j + w_2 s_j^2)                            obstacle slack (ours, see below)

The paper writes the last term as (u + G): what it means is the deviation of the input from
hover, u^r = [m g, 0, 0] (``input_reference: hover``); ``feedforward`` uses the input that
produces the reference acceleration instead. The paper's sum runs the inputs to j = N as well;
u_N acts after the horizon, so it is left out.

The model carries the disturbance observer's acceleration bias d (model.py; ours) as a
parameter, constant over the horizon: one compiled solver serves every value of d, and u^r's
hover is the input that balances gravity and d (model.hover_input).

Constraints, j over the whole horizon:
- input bounds u_min <= u_j <= u_max (eqs. 15/19: the paper prints them reversed,
  u_max <= u <= u_min; the meaning, inputs inside their bounds, is what is implemented);
- rate bounds |phi_d,j - phi_d,j-1| <= dphi_max and the same for theta (eqs. 16-18), per step,
  with phi_d,-1 the last applied command;
- the obstacle spheres h_ij = (r_s + r_d + r_extra_i)^2 - |p^o_ij - p_j|^2 <= 0 for j = 1..N
  along each obstacle i's predicted path (eq. 19 prints h > 0; the meaning, stay outside, is
  implemented), for up to K = ``max_obstacles`` obstacles (ours: the paper has one); r_extra_i
  >= 0 is the margin the MPC adds from the prediction's uncertainty. They are softened:
  h_ij <= s_j, s_j >= 0 (one slack per stage for all obstacles: the worst one is what it
  pays for) with an exact L1 penalty w_1 (plus a small quadratic w_2 for conditioning), so an
  obstacle that appears inside its sphere never makes the problem infeasible; the penetration
  that remains is reported. A slot without an obstacle has its rows switched off per solve
  (no upper bound: solvers.py), so it changes nothing in the solution.

Transcription: multiple shooting with explicit RK4 over each Ts (``integrator: rk4``, default;
the paper's forward Euler is ``euler``). RK4 because with Ts = 33 ms and the 0.2 s attitude
time constant Euler's one-step error in the attitude is ~1 % and accumulates over a 2 s horizon,
while RK4 costs only 4 model evaluations per stage in generated code. The state is augmented
with the previous input, z = [x, u_{j-1}], so that the rate bounds and Q_du are stage-local
(what structure-exploiting QP solvers such as HPIPM need). Stage k of the decision vector is
[z_k (11), u_k (3), s_k (1)]; the obstacle constraint of stage k is on the state its input
produces, h(F(z_k, u_k)), i.e. on x_{k+1}. ``single_shooting`` keeps only the inputs and
slacks as variables (for PANOC, which handles box constraints by projection and everything else
by an augmented Lagrangian).
"""
import math

import numpy as np

from paced5g_control.model import NU, NX, dynamics, input_for_acceleration, rk4_step

NZ = NX + NU      # augmented state z = [x, u_prev]
NV = NU + 1       # stage variables besides z: u and the obstacle slack s
NG_RATE = 2       # stage constraints after the K obstacle rows: roll rate, pitch rate
FAR_AWAY = 1.0e3  # [m] where an absent obstacle is put (its constraint is switched off as well)


# --------------------------------------------------------------------------------------------
# numeric helpers shared by the solver wrapper and the tests (the command clip is contract's)


def obstacle_path(p_o, v_o, cfg):
    """Positions of the obstacle at t_j = j Ts, j = 0..N: exact free fall from (p_o, v_o).

    The paper evolves the obstacle with explicit Euler steps over the horizon; Euler's
    position lags the exact parabola by g Ts t / 2 (0.33 m after 2 s at Ts = 1/30), so the
    closed form of the same model (gravity the only force) is used.
    """
    t = np.arange(cfg.horizon + 1) * cfg.Ts
    g = np.array([0.0, 0.0, -cfg.obstacle_gravity])
    return np.asarray(p_o, float)[None, :] + t[:, None] * np.asarray(v_o, float)[None, :] + 0.5 * t[:, None] ** 2 * g


def obstacle_paths(rows, cfg):
    """(K, N+1, 3) paths, (K,) active flags and (K,) margins r_extra of up to K rows
    [p (3), v (3), r_extra] (slots beyond the rows: far away, inactive, margin 0)."""
    K, n = cfg.max_obstacles, cfg.horizon + 1
    paths, active, extra = np.full((K, n, 3), FAR_AWAY), np.zeros(K, bool), np.zeros(K)
    for i, row in enumerate(np.asarray(rows, dtype=float).reshape(-1, 7)[:K]):
        paths[i] = obstacle_path(row[0:3], row[3:6], cfg)
        active[i], extra[i] = True, row[6]
    return paths, active, extra


def sphere_clearance(X, paths, active, radii):
    """(worst penetration [m] (0: none), smallest distance [m] (inf: no obstacle)) of the positions
    X[1:] against the active obstacles' paths[:, 1:] and spheres of ``radii`` (K,)."""
    if not np.any(active):
        return 0.0, math.inf
    P = np.asarray(X)[1:, 0:3]
    d = np.linalg.norm(np.asarray(paths)[active][:, 1:] - P[None], axis=2)      # (A, N)
    worst = np.max(np.asarray(radii, dtype=float)[active] - d.min(axis=1))
    return float(max(0.0, worst)), float(d.min())


def reference_states(pos, vel, acc, model, cfg, d=None):
    """Reference states x^d (N+1, 8) and inputs u^r (N, 3) from sampled p, v, a (N+1, 3).

    ``hover``: zero attitude and the hover input (the paper; with a bias d the input that
    balances gravity and d). ``feedforward``: the thrust direction and magnitude that realise
    the reference acceleration through eq. 1 with d (inverted for yaw 0).
    """
    pos, vel, acc = (np.asarray(a, dtype=float).reshape(-1, 3) for a in (pos, vel, acc))
    n = pos.shape[0]
    x_ref = np.zeros((n, NX))
    x_ref[:, 0:3], x_ref[:, 3:6] = pos, vel
    u_ref = np.tile(model.hover_input(d), (n, 1))
    if cfg.input_reference == "feedforward":
        f = acc + np.asarray(model.drag)[None, :] * vel
        f[:, 2] += model.gravity
        if d is not None:
            f -= np.asarray(d, dtype=float)[None, :]
        u_ref, x_ref[:, 6:8] = input_for_acceleration(f, model)
        u_ref = np.minimum(np.maximum(u_ref, cfg.u_min), cfg.u_max)
    return x_ref, u_ref[: n - 1]


# --------------------------------------------------------------------------------------------
# the symbolic problem


class NmpcProblem:
    """The NLP of eqs. 17-19 for one configuration, with packing helpers.

    Parameters p (one vector): x0 (8), u_prev (3), x^d (N+1 x 8), u^r (N x 3), K obstacle paths
    (N+1 x 3 each), their active flags (K), their margins r_extra (K), disturbance d (3).
    Decision vector w (multiple shooting): per stage k < N [z_k (11), u_k (3), s_k (1)], then
    z_N; single shooting: per stage [u_k, s_k]. Stage constraints: K sphere rows, then the roll
    and pitch rate rows.
    """

    def __init__(self, cfg, model):
        import casadi as ca

        cfg.check()
        self.cfg, self.model = cfg, model
        self.N = N = cfg.horizon
        self.K = K = cfg.max_obstacles
        self.np_ = NX + NU + (N + 1) * NX + N * NU + K * ((N + 1) * 3 + 2) + 3
        self.ms = cfg.transcription == "multiple_shooting"
        z, v, d = ca.SX.sym("z", NZ), ca.SX.sym("v", NV), ca.SX.sym("d", 3)
        self.step_fn = ca.Function("step", [z, v, d], [self._step(z, v, d)])
        self.step_numeric = self._step_interpreted   # a back-end may hand in a compiled one
        self._build(ca)

    def _step_interpreted(self, z, v, d):
        """One stage of the integrator on numbers, (z, v, d) -> z_next (CasADi's SX VM)."""
        return np.asarray(self.step_fn(z, v, d)).reshape(-1)

    # -- stage pieces -------------------------------------------------------------------------
    def _step(self, z, v, d):
        """z_{k+1} = [x after Ts with u (and the bias d) held, u]: the integrator of one stage."""
        import casadi as ca

        x, u = z[0:NX], v[0:NU]
        h = self.cfg.Ts / self.cfg.integrator_steps
        for _ in range(self.cfg.integrator_steps):
            if self.cfg.integrator == "rk4":
                x = rk4_step(x, u, self.model, h, d)
            else:
                x = x + h * dynamics(x, u, self.model, d)
        return ca.vertcat(x, u)

    def _stage_terms(self, ca, z, v, z_next, uref, p_obs, active, extra):
        """Residuals (for the least-squares cost), linear cost and constraints of one stage;
        ``p_obs``: the K obstacles' positions at the stage's end (K x 3)."""
        c = self.cfg
        u, s = v[0:NU], v[NU]
        sq = lambda w: ca.DM(np.sqrt(np.asarray(w)))  # noqa: E731
        res = [sq(c.Q_du) * (u - z[NX:NZ]), sq(c.Q_u) * (u - uref), ca.sqrt(c.slack_l2) * s]
        h = []
        for i in range(self.K):
            d = p_obs[i, :].T - z_next[0:3]
            h.append(active[i] * ((c.r_s + c.r_d + extra[i]) ** 2 - ca.dot(d, d)) - s)
        g = ca.vertcat(*h, u[1] - z[NX + 1], u[2] - z[NX + 2])
        return res, c.slack_l1 * s, g

    def _build(self, ca):
        c, N = self.cfg, self.N
        P = ca.SX.sym("p", self.np_)
        x0, u_prev, xref, uref, pobs, active, extra, dist = self.unpack_params_sym(P)
        sq_x = ca.DM(np.sqrt(np.asarray(c.Q_x)))
        g_lo_stage = [-np.inf] * self.K + [-c.dphi_max, -c.dtheta_max]
        g_hi_stage = [0.0] * self.K + [c.dphi_max, c.dtheta_max]
        w, res, lin, g, lbg, ubg = [], [], 0, [], [], []
        z = ca.vertcat(x0, u_prev)
        if self.ms:
            zk = ca.SX.sym("z0", NZ)
            w.append(zk)
            z = zk
        for k in range(N):
            vk = ca.SX.sym("v%d" % k, NV)
            w.append(vk)
            z_next_pred = self.step_fn(z, vk, dist)
            # (x^d_0 - x_0) is constant (x_0 is given) and omitted
            p_k = ca.vertcat(*[pobs[i][k + 1, :] for i in range(self.K)])
            r_k, l_k, g_k = self._stage_terms(ca, z, vk, z_next_pred, uref[k, :].T, p_k, active, extra)
            if self.ms:
                z_next = ca.SX.sym("z%d" % (k + 1), NZ)
                w.append(z_next)
                g += [z_next_pred - z_next, g_k]          # HPIPM order: gap_k, then stage k
                lbg += [0.0] * NZ + g_lo_stage
                ubg += [0.0] * NZ + g_hi_stage
            else:
                z_next = z_next_pred
                g += [g_k]
                lbg += g_lo_stage
                ubg += g_hi_stage
            res += r_k + [sq_x * (z_next[0:NX] - xref[k + 1, :].T)]
            lin = lin + l_k
            z = z_next
        self.P = P
        self.w = ca.vertcat(*w)
        self.residual = ca.vertcat(*res)
        self.f_lin = lin
        self.f = ca.dot(self.residual, self.residual) + lin
        self.g = ca.vertcat(*g)
        self.lbg, self.ubg = np.array(lbg, dtype=float), np.array(ubg, dtype=float)
        self.nw = self.w.shape[0]
        self.stage = NZ + NV if self.ms else NV             # decision variables per stage
        ng_stage = self.K + NG_RATE
        self.stage_g = NZ + ng_stage if self.ms else ng_stage  # constraints per stage
        off = NZ if self.ms else 0
        # the sphere rows of every stage (stage-major): freed per solve where a slot is empty
        self.sphere_rows = (np.arange(N)[:, None] * self.stage_g + off + np.arange(self.K)[None, :]).reshape(-1)
        self._lbw, self._ubw = self._bound_templates()

    def unpack_params_sym(self, P):
        """(x0, u_prev, x^d, u^r, [K obstacle paths], active (K), r_extra (K), d) of the symbolic P."""
        N, K = self.N, self.K
        i = 0
        out = []
        for rows, cols in ((1, NX), (1, NU), (N + 1, NX), (N, NU)) + ((N + 1, 3),) * K + ((1, K), (1, K), (1, 3)):
            n = rows * cols
            blk = P[i:i + n]
            out.append(blk if rows == 1 else blk.reshape((cols, rows)).T)
            i += n
        return out[:4] + [out[4:4 + K]] + out[4 + K:]

    # -- numeric packing -----------------------------------------------------------------------
    def pack_params(self, x0, u_prev, x_ref, u_ref, obs_paths, obs_active, d=None, obs_extra=None):
        """One parameter vector; row-major blocks (CasADi reshapes column-major: see above).
        ``obs_paths`` (K, N+1, 3), ``obs_active`` (K,), ``obs_extra`` (K,) (None: 0); fewer
        slots (one path (N+1, 3) and a bool, say) fill the first ones, the rest are inactive."""
        N, K = self.N, self.K
        paths = np.full((K, N + 1, 3), FAR_AWAY)
        given = np.asarray(obs_paths, float).reshape(-1, N + 1, 3)
        paths[:len(given)] = given
        active = np.zeros(K)
        act = np.asarray(obs_active, dtype=float).reshape(-1)
        active[:len(act)] = act > 0.5
        extra = np.zeros(K)
        if obs_extra is not None:
            ex = np.asarray(obs_extra, float).reshape(-1)
            extra[:len(ex)] = ex
        parts = [np.asarray(x0, float).reshape(NX), np.asarray(u_prev, float).reshape(NU),
                 np.asarray(x_ref, float).reshape(N + 1, NX).reshape(-1),
                 np.asarray(u_ref, float).reshape(N, NU).reshape(-1),
                 paths.reshape(-1), active, extra,
                 np.zeros(3) if d is None else np.asarray(d, float).reshape(3)]
        return np.concatenate(parts)

    @staticmethod
    def disturbance_from_params(p):
        """d as packed by :meth:`pack_params` (the last block)."""
        return np.asarray(p[-3:], dtype=float)

    def _bound_templates(self):
        c = self.cfg
        lo = np.full(self.nw, -np.inf)
        hi = np.full(self.nw, np.inf)
        off = NZ if self.ms else 0
        for k in range(self.N):
            i = k * self.stage + off
            lo[i:i + NU], hi[i:i + NU] = c.u_min, c.u_max
            lo[i + NU] = 0.0
        return lo, hi

    def obstacles_from_params(self, p):
        """(paths (K, N+1, 3), active (K,) bool, r_extra (K,)) as packed by :meth:`pack_params`."""
        N, K = self.N, self.K
        i = NX + NU + (N + 1) * NX + N * NU
        j = i + K * (N + 1) * 3
        return np.asarray(p[i:j]).reshape(K, N + 1, 3), np.asarray(p[j:j + K]) > 0.5, np.asarray(p[j + K:j + 2 * K])

    def obstacle_from_params(self, p):
        """(path (N+1, 3), active) of the first slot (a one-obstacle OCP's view, acados_anchor's)."""
        paths, active, _ = self.obstacles_from_params(p)
        return paths[0], bool(active[0])

    def radii(self, extra):
        """The spheres' radii r_s + r_d + r_extra (K,) [m]."""
        return self.cfg.r_s + self.cfg.r_d + np.asarray(extra, dtype=float)

    def constraint_bounds(self, p):
        """(lbg, ubg) for the parameters ``p``: the sphere rows of inactive slots have no upper
        bound, so they leave the problem (an interior point method then carries them as free
        rows; HPIPM masks them, solvers.RtiHpipm)."""
        active = self.obstacles_from_params(p)[1]
        if np.all(active):
            return self.lbg, self.ubg
        ubg = self.ubg.copy()
        ubg[self.sphere_rows.reshape(self.N, self.K)[:, ~active]] = np.inf
        return self.lbg, ubg

    def bounds(self, x0, u_prev):
        """lbw, ubw: inputs in their bounds, slack >= 0, z_0 = [x0, u_prev] (multiple shooting)."""
        lo, hi = self._lbw.copy(), self._ubw.copy()
        if self.ms:
            lo[:NX] = hi[:NX] = np.asarray(x0, float).reshape(NX)
            lo[NX:NZ] = hi[NX:NZ] = np.asarray(u_prev, float).reshape(NU)
        return lo, hi

    def split(self, w):
        """Decision vector -> (Z (N+1, 11) or None, U (N, 3), S (N,))."""
        w = np.asarray(w, dtype=float).reshape(-1)
        N, st = self.N, self.stage
        if self.ms:
            body = w[: N * st].reshape(N, st)
            Z = np.vstack([body[:, :NZ], w[N * st:].reshape(1, NZ)])
            V = body[:, NZ:]
        else:
            Z, V = None, w.reshape(N, NV)
        return Z, V[:, :NU].copy(), V[:, NU].copy()

    def join(self, Z, U, S):
        N = self.N
        V = np.hstack([np.asarray(U, float).reshape(N, NU), np.asarray(S, float).reshape(N, 1)])
        if not self.ms:
            return V.reshape(-1)
        Z = np.asarray(Z, float).reshape(N + 1, NZ)
        return np.concatenate([np.hstack([Z[:N], V]).reshape(-1), Z[N]])

    def simulate(self, x0, u_prev, U, d=None):
        """States x_0..x_N (N+1, 8) from x0 under U (and the bias d) with the NMPC's own integrator."""
        z = np.concatenate([np.asarray(x0, float), np.asarray(u_prev, float)])
        d = np.zeros(3) if d is None else np.asarray(d, float)
        out = np.empty((self.N + 1, NZ))
        out[0] = z
        v = np.zeros(NV)
        for k, u in enumerate(np.asarray(U, float).reshape(self.N, NU)):
            v[:NU] = u
            out[k + 1] = self.step_numeric(out[k], v, d)
        return out[:, :NX].copy()

    def guess(self, x0, u_prev, U=None, d=None):
        """A consistent initial guess: U (default hover against d) simulated from x0, zero slack."""
        U = np.tile(self.model.hover_input(d), (self.N, 1)) if U is None else np.asarray(U, float)
        U = np.minimum(np.maximum(U, self.cfg.u_min), self.cfg.u_max)
        X = self.simulate(x0, u_prev, U, d)
        Uprev = np.vstack([np.asarray(u_prev, float)[None, :], U])
        Z = np.hstack([X, Uprev])
        return self.join(Z, U, np.zeros(self.N))

    def shift(self, w, x0, u_prev, d=None):
        """Warm start: the previous solution advanced one stage, last stage repeated.

        The new initial augmented state is set to [x0, u_prev] (multiple shooting), which opens
        a gap at stage 0 that the next iteration closes.
        """
        w = np.asarray(w, dtype=float).reshape(-1)
        N, st = self.N, self.stage
        out = np.empty_like(w)
        if not self.ms:
            body = w.reshape(N, st)
            out.reshape(N, st)[:-1] = body[1:]
            out.reshape(N, st)[-1] = body[-1]
            return out
        # stage k of the result is stage k+1 of w: one slice moves [z_k, v_k] and z_N along
        out[: N * st - st] = w[st: N * st]
        last = w[(N - 1) * st: N * st]                      # [z_{N-1}, v_{N-1}]
        z_n = w[N * st:]
        out[(N - 1) * st:(N - 1) * st + NZ] = z_n
        out[(N - 1) * st + NZ: N * st] = last[NZ:]          # v_{N-1} repeated
        v = last[NZ:].copy()
        v[NU:] = 0.0
        out[N * st:] = self.step_numeric(z_n, v, np.zeros(3) if d is None else np.asarray(d, float))
        out[:NX], out[NX:NZ] = np.asarray(x0, float).reshape(NX), np.asarray(u_prev, float).reshape(NU)
        return out

    def trajectory(self, w, x0, u_prev, d=None):
        """(X (N+1, 8), U (N, 3), S (N,)) of a decision vector; states simulated if single shooting."""
        Z, U, S = self.split(w)
        X = self.simulate(x0, u_prev, U, d) if Z is None else Z[:, :NX]
        return X, U, S


def obstacle_clearance(X, obs_paths, obs_active, cfg):
    """(worst penetration of the safety sphere r_s + r_d [m] (0: none), smallest distance [m])
    over j = 1..N and the active obstacles; one path (N+1, 3) and a bool, or (K, N+1, 3), (K,)."""
    paths = np.asarray(obs_paths, dtype=float).reshape(-1, cfg.horizon + 1, 3)
    active = np.asarray(obs_active, dtype=bool).reshape(-1)
    return sphere_clearance(X, paths, active, np.full(len(active), cfg.r_s + cfg.r_d))

