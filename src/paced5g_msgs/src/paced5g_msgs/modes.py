"""ControlStamped.mode and .health values as plain Python, for code that runs without the generated messages.

The one definition is ``msg/ControlStamped.msg``; these mirror it and a unit test parses the
.msg file and fails when they differ.
"""
MODE_OPTIMAL = 0        # solver result on the predicted state
MODE_SHIFTED = 1        # fallback: the last solved plan, shifted by the steps since it was made
MODE_HOVER = 2          # fallback: hover thrust, level attitude
MODE_UNCOMPENSATED = 3  # solver result on the raw odometry (estimator off: the paper's "without")

MODE_NAMES = {MODE_OPTIMAL: "optimal", MODE_SHIFTED: "shifted", MODE_HOVER: "hover",
              MODE_UNCOMPENSATED: "uncompensated"}
SOLVED_MODES = (MODE_OPTIMAL, MODE_UNCOMPENSATED)

HEALTH_OPTIMAL = 0      # solved this step on a fresh state
HEALTH_DEGRADED = 1     # fallback from a solved plan at most mpc.blind_after old, fresh state
HEALTH_BLIND = 2        # no fresh solved plan behind it: the onboard failsafe takes over

HEALTH_NAMES = {HEALTH_OPTIMAL: "optimal", HEALTH_DEGRADED: "degraded", HEALTH_BLIND: "blind"}
