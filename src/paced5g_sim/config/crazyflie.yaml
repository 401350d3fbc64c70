# Crazyflie 2.0 simulator (onboard graph). Loaded at the launch root; the scenario is loaded
# separately into crazyflie_sim/scenario (see launch/sim.launch and config/scenarios/).
crazyflie_sim:
  dt: 0.002                 # physics step [s] (RK4); the firmware period must be a multiple
  real_time_factor: 1.0     # sim seconds per wall second
  publish_clock: false      # publish /clock (sim time); set /use_sim_time for the other nodes
  clock_rate: 500.0         # /clock messages per sim second when publish_clock [Hz]
  ground_truth_rate: 500.0  # sim/ground_truth rate [Hz] (full physics rate by default)
  max_lag: 0.1              # wall-clock stall [s] after which the schedule shifts instead of catching up
  stats_file: ""            # write the counters as JSON here at shutdown ("" = don't)
  clock_offset: 0.0         # [s] added to the odometry stamps only (tests: a drone PC clock that is off;
                            # sim/ground_truth stays true time); sim.launch / onboard.launch clock_offset:=
  angle_max: 30.0           # roll/pitch clamp [deg] (driver's documented range; see README)
  yaw_rate_max: 200.0       # yaw rate clamp [deg/s]
  # How the simulated truth departs from the controller's model (paced5g_control/config/model.yaml:
  # 0.027 kg, roll/pitch first order tau 0.2 s gain 1). The physics and firmware sections below are
  # the nominal Crazyflie, which matches that model; a preset says what changes (paced5g_sim/mismatch.py,
  # README.md "Model mismatch", docs/sources.md#crazyflie-mismatch). Pick one here, with sim.launch's
  # mismatch:=NAME, or load_config(mismatch=NAME).
  mismatch: realistic       # nominal | realistic | stress
  mismatch_presets:
    nominal: {}             # no departure: exactly the sections below
    realistic:
      mass_scale: 1.10      # 0.0297 kg: markers and battery on the 27 g airframe (firmware CF_MASS is 0.029)
      battery_sag: 0.10     # 10 % less thrust per PWM ...
      battery_sag_time: 300.0   # ... after this long with the motors running [s], linearly
      physics:              # slower motors than RotorS' (mean 70 ms over speeding up and slowing down)
        motor_tau_up: 0.05
        motor_tau_down: 0.09
      firmware:             # the cascaded PID retuned for them: a 5 deg step reaches 63 % after ~145 ms, S-shaped
        attitude_kp: 5.8
        rate_kp: [40.0, 40.0, 20.0]
        rate_ki: [20.0, 20.0, 10.0]
    stress:
      base: realistic       # realistic's motors, gains and battery sag, then:
      mass_scale: 1.20      # 0.0324 kg
      attitude_time_scale: 1.5  # the whole attitude response 1.5x slower
      wind: [0.5, 0.0, 0.0]     # [m/s], world frame
      gust_intensity: 0.2       # rms per axis [m/s]
      gust_time_constant: 1.0   # [s] (Dryden L/V: 0.5 m at 0.5 m/s)
      seed: 1
  mismatch_overrides: {}    # merged on top of the chosen preset (same keys), e.g. {mass_scale: 1.2}
  physics:
    mass: 0.027                     # [kg]
    inertia: [16.57e-6, 16.66e-6, 29.26e-6]   # Ixx, Iyy, Izz [kg m^2] (Förster 2015)
    arm_length: 0.046               # [m]
    gravity: 9.81                   # [m/s^2]
    # f = k_f Omega^2. Chosen so the hover rotor speed (1691 rad/s) with RotorS' rotor drag
    # coefficient gives the MPC model's horizontal drag A = 4 k_drag Omega / m = 0.23 1/s.
    motor_constant: 2.315e-8        # [N/(rad/s)^2]
    moment_constant: 0.005964552    # yaw torque per newton [m] (CrazyS)
    rotor_drag_coefficient: 9.1785e-7  # [N/((rad/s)(m/s))] (RotorS/CrazyS)
    vertical_drag: 0.0027           # along the body z axis [N/(m/s)] (0.1 1/s, the model's A_z)
    motor_tau_up: 0.0125            # rotor time constant, speeding up [s] (RotorS/CrazyS)
    motor_tau_down: 0.025           # slowing down [s]
    max_motor_pwm: 65535            # per-motor thrust limit: Förster's map at this command
  firmware:
    rate: 500.0                     # attitude loop [Hz]
    attitude_kp: 4.85               # [1/s]: closed-loop roll/pitch tau ~0.2 s (test_physics)
    yaw_kp: 3.0                     # [1/s]
    rate_kp: [45.0, 45.0, 20.0]     # [1/s]
    rate_ki: [60.0, 60.0, 10.0]     # [1/s^2]
    rate_integral_limit: 1.0        # [rad]
    rate_max: 12.566                # [rad/s]
    level_timeout: 0.5              # no setpoint for this long: level attitude [s]
    cutoff_timeout: 2.0             # ... this long: motors off, thrust locked [s]
  mocap:
    rate: 100.0                     # [Hz]
    position_noise: 0.0003          # std per axis [m] (Vicon: sub-millimetre)
    orientation_noise: 0.001        # std per axis [rad]
    velocity_cutoff: 20.0           # low-pass of the finite-difference velocity [Hz]
    seed: 1
    output: odometry                # odometry (velocity estimated here) | transform | pose: a bridge's poses
                                    # for mocap_to_odometry (onboard.launch mocap:=transform sets it and starts it)
    stamp_jitter: 0.0005            # transform/pose: std of a stamp's error [s] (clipped at 3 std)
    occlusions: []                  # transform/pose: [[t_start, duration], ...] [s, scenario time]: no poses
