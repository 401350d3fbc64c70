# The onboard driver on crazyflie-lib-python (nodes/cflib_driver, launch: onboard.launch driver:=cflib).
# Loaded at the launch root (keyed by node name); paced5g_sim.cflib_link.CflibDriverParams.
cflib_driver:
  uri: radio://0/80/2M/E7E7E7E7E7   # the Crazyflie's radio address (launch arg uri:=)
  stale_timeout: 0.3   # [s] without cmd_vel: counted and warned; nothing is ever re-sent
  stop_after: 2.0      # [s] without cmd_vel: send_stop_setpoint; a zero-thrust cmd_vel re-arms
  battery_period: 0.5  # [s] period of the pm.vbat log block (published on battery)
  arm: false           # true: arming request before the unlock (firmware built without auto-arming)
  check_rate: 20.0     # [Hz] staleness check
