"""The control package's parameter sets against the shipped YAML files and the launch files.

Code and configuration cannot drift: every shipped key is a field of its typed set, every field
is shipped (but the few named below), and the dataclass defaults equal the shipped values. The
launch files load exactly the files of the sections their nodes read (the pod manifests are
checked the same way in tests/deploy/test_manifests.py).
"""
import dataclasses
import os
import sys
import xml.etree.ElementTree as ET

import pytest

from paced5g_control import config_files as F
from paced5g_control import params as P
from paced5g_control.mpc_core import MpcCore
from paced5g_msgs.crazyflie_cmd import pwm_to_thrust

HERE = os.path.dirname(os.path.abspath(__file__))
PKG_DIR = os.path.normpath(os.path.join(HERE, "..", ".."))
CONFIG = os.path.join(PKG_DIR, "config")

# Fields that are deliberately not in the files, and shipped keys that are no field.
NOT_SHIPPED = {
    "nmpc": {"transcription"},                # chosen by the solver back-end (solvers.py)
}
SHIPPED_NOT_FIELDS = {}
# Defaults that are not the shipped value, and why.
DEFAULT_DIFFERS = {
    ("optimizer", "solvers"),   # the back-ends' option mappings; their defaults live in solvers.py
}


def _raw():
    return F.raw_sections(CONFIG)


def test_the_source_layout_is_what_config_dir_finds_without_ros(monkeypatch):
    monkeypatch.setitem(sys.modules, "rospkg", None)   # import rospkg raises ImportError
    assert os.path.samefile(F.config_dir(), CONFIG)


def test_each_file_holds_exactly_its_section():
    assert sorted(os.path.basename(f) for f in os.listdir(CONFIG) if f.endswith(".yaml")) == sorted(F.FILES.values())
    assert set(_raw()) == set(F.SETS) == set(F.FILES)


@pytest.mark.parametrize("section", sorted(F.SETS))
def test_shipped_keys_are_exactly_the_fields(section):
    cls = F.SETS[section]
    keys = set(_raw()[section])
    names = {f.name for f in dataclasses.fields(cls)}
    assert keys - names == SHIPPED_NOT_FIELDS.get(section, set()), "shipped keys that are no field"
    assert names - keys == NOT_SHIPPED.get(section, set()), "fields the file does not ship"


def test_the_nested_delay_settings_are_all_shipped():
    keys = set(_raw()["state_estimator"]["delay"])
    assert keys == {f.name for f in dataclasses.fields(P.DelayConfig)}


@pytest.mark.parametrize("section", sorted(F.SETS))
def test_defaults_equal_the_shipped_values(section):
    shipped = getattr(F.shipped(CONFIG), section)
    default = F.SETS[section]()
    differ = {f.name: (getattr(shipped, f.name), getattr(default, f.name)) for f in dataclasses.fields(default)
              if getattr(shipped, f.name) != getattr(default, f.name) and (section, f.name) not in DEFAULT_DIFFERS}
    assert differ == {}, "code defaults (right) and config/%s (left) disagree" % F.FILES[section]


def test_one_home_for_ts_and_n():
    raw = _raw()
    for section, values in raw.items():
        if section != "nmpc":
            assert not {"Ts", "dt", "rate", "horizon", "N"} & set(values), section
    cfg = F.shipped(CONFIG)
    assert cfg.nmpc.rate == pytest.approx(30.0) and cfg.nmpc.horizon == 60
    assert cfg.trajectory_generator.points(cfg.nmpc) == 60 + 15


@pytest.mark.parametrize("section", sorted(F.SETS))
def test_round_trip_and_unknown_keys(section):
    cls = F.SETS[section]
    p = cls()
    assert cls.from_dict(p.to_dict()) == p
    with pytest.raises(ValueError, match="unknown parameter"):
        cls.from_dict({"no_such_key": 1})


def test_nmpc_thrust_bounds_come_from_the_motor_command():
    cfg = P.NmpcConfig.from_dict({"thrust_min_pwm": 20000, "thrust_max_pwm": 50000})
    assert cfg.thrust_min == pwm_to_thrust(20000.0) and cfg.thrust_max == pwm_to_thrust(50000.0)
    for bad in ({"thrust_max_pwm": 60000, "thrust_max": 0.5}, {"thrust_max_pwm": True}, {"thrust_max_pwm": 70000},
                {"thrust_min_pwm": 60000, "thrust_max_pwm": 10000}):
        with pytest.raises(ValueError):
            P.NmpcConfig.from_dict(bad)


@pytest.mark.parametrize("section,bad", [
    ("uav_model", {"mass": 0.0}), ("uav_model", {"drag": [0.1]}), ("nmpc", {"horizon": 0}),
    ("nmpc", {"Q_u": [1.0, -1.0, 1.0]}), ("nmpc", {"integrator": "midpoint"}), ("optimizer", {"solver": "osqp"}),
    ("optimizer", {"solvers": {"osqp": {}}}), ("mpc", {"time_budget": 0.0}), ("mpc", {"service": ""}),
    ("state_estimator", {"predictor": "magic"}), ("state_estimator", {"compensation": 1}),
    ("state_estimator", {"delay": {"method": "median"}}), ("trajectory_generator", {"shape": "spiral"}),
    ("trajectory_generator", {"hold": -1.0}), ("trajectory_generator", {"center": [0.0, 0.0, 0.0]}),
])
def test_out_of_range_values_raise(section, bad):
    with pytest.raises(ValueError):
        F.SETS[section].from_dict(bad)


def test_the_mpc_waits_for_a_prediction_only_within_its_period():
    nmpc = P.NmpcConfig()
    P.MpcConfig(wait_for_state=0.03).check_with(nmpc)
    with pytest.raises(ValueError, match="wait_for_state"):
        P.MpcConfig(wait_for_state=0.034).check_with(nmpc)


def test_node_params_reads_the_declared_sections_and_warns_on_a_missing_one():
    server = {"~": {"wait_for_state": 0.01}, "nmpc": {"horizon": 20}}
    warnings = []
    got = F.node_params("mpc", lambda name, default: server.get(name, default), warnings.append)
    assert set(got) == {"mpc", "nmpc", "uav_model"}
    assert got["mpc"].wait_for_state == 0.01 and got["nmpc"].horizon == 20 and got["uav_model"] == P.ModelParams()
    assert warnings == ["mpc: no uav_model parameters (config/model.yaml), using the defaults"]
    bad = F.node_params("mpc", lambda name, default: {"~": {"wait_for_state": 0.05}}.get(name, default))
    with pytest.raises(ValueError, match="wait_for_state"):   # the node builds its core from these at start
        MpcCore(bad["mpc"], bad["nmpc"], bad["uav_model"])


def test_shipped_rejects_a_file_with_another_section(tmp_path):
    for name in F.FILES.values():
        with open(os.path.join(CONFIG, name)) as src, open(str(tmp_path / name), "w") as dst:
            dst.write(src.read())
    with open(str(tmp_path / "mpc.yaml"), "a") as f:
        f.write("nmpc: {horizon: 10}\n")
    with pytest.raises(ValueError, match="exactly the section mpc"):
        F.shipped(str(tmp_path))


# ---- the names a choice may take, against the modules implementing them ----

def test_choice_names_match_their_implementations():
    from paced5g_control import delay_estimator, predictor, trajectory

    assert set(P.PREDICTORS) == set(predictor.PREDICTORS)
    assert set(P.OBSTACLE_MODELS) == set(predictor.OBSTACLE_MODELS) | {"kalman"}   # kalman: obstacle_tracker
    assert set(P.DELAY_METHODS) == set(delay_estimator._CLASSES)
    for name in P.DELAY_METHODS:
        assert delay_estimator.make_delay_estimator({"method": name}).method == name
    for pv in P.PAPER_POSITION_VELOCITY:
        predictor.make_predictor("paper", P.ModelParams(), position_velocity=pv)
    for shape in P.SHAPES:
        assert len(trajectory.make_shape({"shape": shape})(1.0)) == 3


def test_solver_names_match_the_back_ends():
    pytest.importorskip("casadi")
    from paced5g_control import solvers

    assert set(P.SOLVERS) == set(solvers.SOLVERS)
    assert set(_raw()["optimizer"]["solvers"]) == set(P.SOLVERS)


# ---- launch files load exactly what their nodes read ----

def _resolve(path):
    return path.replace("$(find paced5g_control)", PKG_DIR)


def _launch_contents(path):
    """(paced5g_control node types, basenames of paced5g_control config files loaded), includes followed."""
    nodes, files = set(), set()
    for el in ET.parse(path).getroot().iter():
        if el.tag == "node" and el.get("pkg") == "paced5g_control" and el.get("type") in F.NODE_SECTIONS:
            nodes.add(el.get("type"))
        elif el.tag == "rosparam" and el.get("command", "load") == "load" and \
                el.get("file", "").startswith("$(find paced5g_control)/config/") and \
                "/" not in el.get("file")[len("$(find paced5g_control)/config/"):]:   # not config/aggregator/
            files.add(os.path.basename(el.get("file")))
        elif el.tag == "include" and el.get("file", "").startswith("$(find paced5g_control)/"):
            n, f = _launch_contents(_resolve(el.get("file")))
            nodes |= n
            files |= f
    return nodes, files


LAUNCHES = sorted(os.path.join(d, f) for d in (os.path.join(PKG_DIR, "launch"), os.path.join(PKG_DIR, "test", "rostest"))
                  for f in os.listdir(d) if f.endswith((".launch", ".test")))


@pytest.mark.parametrize("path", LAUNCHES, ids=os.path.basename)
def test_launch_files_load_exactly_the_files_their_nodes_read(path):
    nodes, files = _launch_contents(path)
    assert nodes, "no control node in %s" % path
    wanted = {f for n in nodes for f in F.node_files(n)}
    assert files == wanted, "%s starts %s" % (os.path.basename(path), sorted(nodes))


def test_back_end_options_are_typed_and_a_typo_in_them_is_refused():
    opt = F.shipped().optimizer
    rti = opt.options("rti_hpipm")
    assert isinstance(rti, P.RtiHpipmOptions) and rti.codegen is True and rti.iterations == 1
    assert rti.hpipm["iter_max"] == 50
    assert set(P.SOLVER_OPTIONS) == set(P.SOLVERS)
    with pytest.raises(ValueError, match=r"optimizer.solvers.rti_hpipm: unknown parameter\(s\) regularisaton"):
        P.OptimizerConfig.from_dict({"solvers": {"rti_hpipm": {"regularisaton": 1e-6}}})
    with pytest.raises(ValueError, match="iterations must be > 0"):
        P.RtiHpipmOptions.from_dict({"iterations": 0})
