"""The main job's runs, and its tunnel key: what scripts/mission.py flies, so that a benchmark
flies the very same runs (bench_realtime.py: the default mission's scenario 1) (ROS-free).

At the default link profile: scenario 1 with and without the estimator, once more without the
disturbance observer, and scenario 2 (the ball thrown twice); unless ``quick``, scenario 1 both
ways at each of :data:`OTHER_PROFILES`.
"""
import os
import subprocess
import sys

from paced5g_sim.mission.runner import RunSpec

OTHER_PROFILES = ("sa_edge", "nsa_commercial", "cloud")
DEMO_KEY = os.path.join(".paced5g", "tunnel_demo.key")   # under the checkout


def mission_runs(quick=False, profile="default", predictor="rollout", solver="", shape="fast_circle", mismatch=""):
    """The mission's RunSpecs, in the order they fly."""
    m = {"mismatch": mismatch}
    runs = [RunSpec("s1_estimator", "scenario1", True, predictor, profile, solver, shape, **m),
            RunSpec("s1_no_estimator", "scenario1", False, predictor, profile, solver, shape, **m),
            # the estimator without the disturbance observer: what the mismatch costs the paper's model
            RunSpec("s1_no_observer", "scenario1", True, predictor, profile, solver, shape, disturbance=False, **m),
            RunSpec("s2_obstacle", "scenario2", True, predictor, profile, solver, shape, **m)]
    if not quick:
        for prof in OTHER_PROFILES:
            for comp in (True, False):
                runs.append(RunSpec("profile_%s_%s" % (prof, "estimator" if comp else "no_estimator"),
                                    "scenario1", comp, predictor, prof, solver, shape, **m))
    return runs


def mission_run(name, **kw):
    """The mission's run called ``name`` (keywords as :func:`mission_runs`); ValueError if none is."""
    for spec in mission_runs(**kw):
        if spec.name == name:
            return spec
    raise ValueError("the mission has no run %r" % (name,))


def ensure_key(root):
    """The demo tunnel key of the checkout at ``root`` (written once, with paced5g_tunnel.keyfile)."""
    path = os.path.join(root, DEMO_KEY)
    if not os.path.exists(path):
        subprocess.run([sys.executable, "-m", "paced5g_tunnel.keyfile", path], check=True)
    return path
