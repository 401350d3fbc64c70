# The MPC's and the predictors' UAV model (paper eqs. 1-4). Shared by state_estimator,
# optimizer and mpc: read by relative name "uav_model". Nominal Crazyflie 2.0 values; the
# simulator's richer physics (paced5g_sim/config/crazyflie.yaml) is the truth it approximates.
uav_model:
  mass: 0.027            # m [kg]
  gravity: 9.81          # [m/s^2]
  drag: [0.23, 0.23, 0.1]  # diagonal of A [1/s] (rotor drag at hover / m, horizontal)
  alpha_phi: 0.2         # roll time constant [s] (identified first-order inner loop)
  alpha_theta: 0.2       # pitch time constant [s]
  k_phi: 1.0             # roll gain
  k_theta: 1.0           # pitch gain
