# The NMPC of paper eqs. 14-19 (paced5g_control.params.NmpcConfig), SI units, angles in rad.
# The one home of Ts and N: the MPC runs at 1/Ts and the trajectory generator publishes at 1/Ts,
# N + 1 + extra_points points Ts apart. Read by relative name "nmpc" by the optimizer, the mpc
# and the trajectory generator (and the solver cache's build, scripts/setup.sh).
nmpc:
  horizon: 60             # N
  Ts: 0.03333333333333333  # [s] = 1/30: the control period (30 Hz)
  integrator: rk4         # rk4 (ours) | euler (the paper's forward Euler)
  integrator_steps: 1
  Q_x: [40.0, 40.0, 60.0, 4.0, 4.0, 4.0, 0.0, 0.0]   # [p, v, phi, theta] error
  Q_du: [1000.0, 80.0, 80.0]  # input rate [F N, phi_d rad, theta_d rad] per step; damps what the model
                          # lacks (rotor lag, a slower attitude loop): README "Robustness of the weights"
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
  max_obstacles: 3        # K: obstacle spheres per stage in the solver (its structures are sized by it;
                          # inactive slots are switched off per solve and change nothing)
