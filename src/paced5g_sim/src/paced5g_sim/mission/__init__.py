"""The mission runner: simulated flights over the emulated 5G link, recorded for the report.

- :mod:`~paced5g_sim.mission.runner`: :class:`RunSpec` and :func:`run`, one run on one machine;
- :mod:`~paced5g_sim.mission.flight`: the pieces of a flight (link, recorders, onboard side,
  edge, waiting for the loop, flying), also used by the deployment harness;
- :mod:`~paced5g_sim.mission.procs`: the one process helper (start in a session, stop it all).
"""
from paced5g_sim.mission.runner import RunSpec, control_config, lap_time, run

__all__ = ["RunSpec", "control_config", "lap_time", "run"]
