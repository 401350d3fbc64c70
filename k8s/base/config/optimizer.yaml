# Optimizer pod (paper Sec. III): holds the compiled NMPC solver and serves optimizer/solve.
# The problem itself (horizon, Ts, weights, bounds) is the shared key "nmpc" (config/nmpc.yaml),
# read by relative name like uav_model (config/model.yaml). Typed: paced5g_control.params.OptimizerConfig.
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
      hpipm: {mode: speed, iter_max: 50, mu0: 1.0, res_g_max: 1.0e-6, res_b_max: 1.0e-6, res_d_max: 1.0e-6,
              res_m_max: 1.0e-6, pred_corr: 1}   # why: solvers.RtiHpipm (speed_abs stops early here)
    ipopt:
      codegen: true
      ipopt: {tol: 1.0e-6, max_iter: 100, mu_strategy: adaptive, max_wall_time: 0.1}
    panoc:                # never code-generated (see solvers.py)
      alpaqa:
        alm: {tolerance: 1.0e-4, dual_tolerance: 1.0e-4, max_iter: 50, initial_penalty: 1000.0, max_time: 0.2}
        panoc: {max_iter: 500}
        lbfgs: {memory: 20}
