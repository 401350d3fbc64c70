# Trajectory generator (edge pod). Loaded by launch files and by the Kubernetes ConfigMap.
trajectory_generator:
  rate: 30.0          # publish rate [Hz]
  dt: 0.0333333333    # reference sample time Ts [s] (= MPC Ts)
  horizon: 60         # N: points published = N + 1
  shape: fast_circle  # circle (paper: w = 0.05 rad/s), fast_circle, hover
  radius: 1.0         # [m]
  speed: 0.5          # fast_circle tangential speed [m/s]
  center: [0.0, 0.0]  # [m]
  z: 0.8              # [m]
