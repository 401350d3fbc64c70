# Optimizer pod (paper Sec. III): holds the compiled NMPC solver and serves optimizer/solve.
# The problem itself (horizon, weights, bounds) is the shared key "nmpc" below: the mpc node
# reads it too (Ts, bounds for its fallback), by relative name like uav_model (model.yaml).
optimizer:
  solver: rti_hpipm       # rti_hpipm (default: Gauss-Newton RTI + HPIPM) | ipopt | panoc (alpaqa, the paper's)
  cache_dir: ""           # compiled solvers; "" = $PACED5G_SOLVER_CACHE or <workspace>/.paced5g/solver_cache
  compiler: gcc
  compiler_flags: [-O1]   # -O1 compiles the N = 60 problem ~2x faster than -O2 and runs as fast
  solvers:                # options of each back-end (paced5g_control.solvers)
    rti_hpipm:
      codegen: true       # generate C once, compile, cache (false: CasADi's SX virtual machine)
      iterations: 1       # Gauss-Newton iterations per call (1 = real-time iteration)
      extra_iterations: 2 # more while the new plan still enters the sphere by more than ...
      extra_iterations_threshold: 0.02  # ... this [m] (a ball just thrown)
      regularisation: 1.0e-8
      hpipm: {mode: speed_abs, iter_max: 50, res_g_max: 1.0e-6, res_b_max: 1.0e-6, res_d_max: 1.0e-6, res_m_max: 1.0e-6,
              pred_corr: 0}
    ipopt:
      codegen: true
      ipopt: {tol: 1.0e-6, max_iter: 100, mu_strategy: adaptive, max_wall_time: 0.1}
    panoc:                # never code-generated (see solvers.py)
      alpaqa:
        alm: {tolerance: 1.0e-4, dual_tolerance: 1.0e-4, max_iter: 50, initial_penalty: 1000.0, max_time: 0.2}
        panoc: {max_iter: 500}
        lbfgs: {memory: 20}

# The NMPC of paper eqs. 14-19 (paced5g_control.nmpc.NmpcConfig), SI units, angles in rad.
nmpc:
  horizon: 60             # N
  Ts: 0.0333333333        # [s] (= 1 / mpc.rate)
  integrator: rk4         # rk4 (ours) | euler (the paper's forward Euler)
  integrator_steps: 1
  Q_x: [40.0, 40.0, 60.0, 4.0, 4.0, 4.0, 0.0, 0.0]   # [p, v, phi, theta] error
  Q_du: [20.0, 8.0, 8.0]  # input rate [F N, phi_d rad, theta_d rad] per step
  Q_u: [10.0, 1.0, 1.0]   # input minus u^r
  input_reference: hover  # hover (the paper's "u + G") | feedforward (input of the reference acceleration)
  thrust_min_pwm: 10000   # F bounds as the Crazyflie's motor command, converted with Förster's map
  thrust_max_pwm: 60000   # (paced5g_msgs.crazyflie_cmd): 0.052 N .. 0.557 N
  angle_max: 0.4363       # |phi_d|, |theta_d| [rad] (25 deg; the driver clamps at 30)
  dphi_max: 0.1           # |phi_d,j - phi_d,j-1| per step [rad] (eq. 17)
  dtheta_max: 0.1         # (eq. 18)
  r_s: 0.2                # safety radius [m]
  r_d: 0.1                # obstacle radius [m]
  slack_l1: 2000.0        # exact penalty on the sphere violation h > 0 [1/m^2]
  slack_l2: 1000.0        # its quadratic part [1/m^4]
  obstacle_gravity: 9.81  # [m/s^2]
