# One MPC step: what the optimizer did and how the command was chosen.
# header.stamp: the stamp of the command it produced (taken before the solve).
Header header
uint64 seq                 # seq of that command
string solver              # "rti_hpipm", "ipopt", "panoc", ...
string status              # solver's own status string
bool success               # the optimizer solved this step (false: a fallback was sent)
uint8 mode                 # ControlStamped.MODE_* of the command sent
uint8 health               # ControlStamped.HEALTH_* of the command sent
float64 plan_age           # time since the solved plan behind the command was made [s] (0: solved now)
uint32 iterations
float64 solve_time         # wall time of the solve [s]
float64 cost               # objective value
float64 obstacle_violation # worst penetration of the safety sphere over the horizon [m] (0 = none)
float64 min_obstacle_distance # smallest predicted UAV-obstacle distance over the horizon [m] (inf: no obstacle)
float64 tau                # delay the initial state was predicted over [s]
float64 reference_offset   # time shift applied to align the reference with the state [s]
bool deadline_missed       # the step took longer than its period
float64[] predicted_positions # predicted UAV path behind the command, rows of 3 [x, y, z] [m] (empty: hover)
# Cumulative counters are not here: the mpc and optimizer nodes publish them at 1 Hz on
# diagnostics (diagnostic_msgs/DiagnosticArray).
