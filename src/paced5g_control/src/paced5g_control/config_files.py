"""Where the control package's parameters live and who reads them (ROS-free).

Each shipped file holds exactly one section (``FILES``); which sections a node reads is
``NODE_SECTIONS``, and the launch files and pod manifests load exactly those files
(test_params and tests/deploy check both). :func:`shipped` reads the package's own files into a
:class:`Shipped` of typed sets (the mission runner and the report take r_s and r_d from it);
:func:`config_dir` finds them with rospkg, or in this package's source layout when ROS is absent;
:func:`node_params` is what a node reads from the parameter server.
"""
import os
from dataclasses import dataclass

import yaml

from paced5g_control.live_view import LiveViewParams
from paced5g_control.params import (
    EstimatorConfig,
    ModelParams,
    MpcConfig,
    NmpcConfig,
    OptimizerConfig,
    TrajectoryConfig,
)

PACKAGE = "paced5g_control"

SETS = {"uav_model": ModelParams, "nmpc": NmpcConfig, "optimizer": OptimizerConfig, "mpc": MpcConfig,
        "state_estimator": EstimatorConfig, "trajectory_generator": TrajectoryConfig, "live_view": LiveViewParams}
FILES = {"uav_model": "model.yaml", "nmpc": "nmpc.yaml", "optimizer": "optimizer.yaml", "mpc": "mpc.yaml",
         "state_estimator": "estimator.yaml", "trajectory_generator": "trajectory.yaml",
         "live_view": "live_view.yaml"}
# The sections each node reads; its own is its private namespace "~", the others relative names.
NODE_SECTIONS = {
    "trajectory_generator": ("trajectory_generator", "nmpc", "state_estimator"),  # its limits (odometry)
    "state_estimator": ("state_estimator", "nmpc", "uav_model"),   # nmpc: the input bounds (saturation)
    "optimizer": ("optimizer", "nmpc", "uav_model"),
    "mpc": ("mpc", "nmpc", "uav_model"),
    "live_view": ("live_view", "nmpc"),   # nmpc: r_s and r_d, the sphere it draws
}


def node_files(node):
    """The config files a node needs loaded (launch files, pod manifests), in NODE_SECTIONS order."""
    return [FILES[s] for s in NODE_SECTIONS[node]]


@dataclass
class Shipped:
    """One typed set per section (attribute = section name)."""

    uav_model: ModelParams
    nmpc: NmpcConfig
    optimizer: OptimizerConfig
    mpc: MpcConfig
    state_estimator: EstimatorConfig
    trajectory_generator: TrajectoryConfig
    live_view: LiveViewParams


def config_dir():
    """This package's config/: rospkg's answer, else the source layout next to this module."""
    try:
        import rospkg

        return os.path.join(rospkg.RosPack().get_path(PACKAGE), "config")
    except Exception as e:  # noqa: BLE001 - no rospkg (no ROS), or the package not on its path
        reason = e
    here = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "config"))
    if os.path.isdir(here):
        return here
    raise FileNotFoundError("config/ of %s not found (%s)" % (PACKAGE, reason))


def load_file(path):
    """A YAML file's top-level mapping ({} if empty)."""
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict):
        raise ValueError("%s: not a mapping" % path)
    return data


def raw_sections(directory=None):
    """{section: mapping} as the shipped files hold them; each file must hold just its section."""
    directory = directory or config_dir()
    out = {}
    for section, name in FILES.items():
        data = load_file(os.path.join(directory, name))
        if set(data) != {section}:
            raise ValueError("%s must hold exactly the section %s, has %s" % (name, section, sorted(data)))
        out[section] = data[section]
    return out


def from_sections(mappings):
    """A Shipped from {section: mapping}; a missing section takes the defaults."""
    unknown = sorted(set(mappings) - set(SETS))
    if unknown:
        raise ValueError("unknown parameter section(s) %s" % ", ".join(unknown))
    return Shipped(**{s: cls.from_dict(mappings.get(s)) for s, cls in SETS.items()})


def shipped(directory=None):
    """The package's shipped configuration, typed and checked (``directory``: another config dir)."""
    cfg = from_sections(raw_sections(directory))
    cfg.mpc.check_with(cfg.nmpc)
    return cfg


def node_params(node, get_param, warn=None):
    """{section: typed set} that ``node`` reads; ``get_param(name, default)`` is rospy.get_param
    (the node's own section is read as "~", the shared ones by relative name). A section absent
    from the parameter server takes the defaults (equal to the shipped file) and is reported to
    ``warn(message)`` (rospy.logwarn): a launch file that forgot a file still flies, but says so."""
    out = {}
    for s in NODE_SECTIONS[node]:
        value = get_param("~" if s == node else s, None)
        if value is None and warn is not None:
            warn("%s: no %s parameters (config/%s), using the defaults" % (node, s, FILES[s]))
        out[s] = SETS[s].from_dict(value)
    return out   # MpcCore checks mpc against nmpc (check_with) where it combines them
