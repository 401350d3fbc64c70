"""Workspace-level checks: the vcstool file, package manifests, README commands."""
import os
import re
import xml.etree.ElementTree as ET

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ["paced5g_control", "paced5g_msgs", "paced5g_sim", "paced5g_tunnel"]


def test_repos_file_is_vcstool_format():
    with open(os.path.join(ROOT, "catkin_ws.repos")) as f:
        data = yaml.safe_load(f)
    repos = data["repositories"]
    assert {"crazyflie_ros", "vicon_bridge"} <= set(repos)
    for name, spec in repos.items():
        assert set(spec) == {"type", "url", "version"}, name
        assert spec["type"] == "git"
        assert re.match(r"^https://[\w.-]+/[\w.-]+/[\w.-]+\.git$", spec["url"]), spec["url"]
        assert spec["version"]
        assert name not in PACKAGES


def test_packages_are_catkin_format2_with_matching_names():
    for pkg in PACKAGES:
        root = ET.parse(os.path.join(ROOT, "src", pkg, "package.xml")).getroot()
        assert root.get("format") == "2"
        assert root.findtext("name") == pkg
        assert root.findtext("buildtool_depend") == "catkin"
        with open(os.path.join(ROOT, "src", pkg, "CMakeLists.txt")) as f:
            assert "project(%s)" % pkg in f.read()


def test_readme_names_the_two_commands_and_they_exist():
    with open(os.path.join(ROOT, "README.md")) as f:
        text = f.read()
    head = text[:3000]
    for cmd in ("scripts/run_mission.sh", "scripts/run_tests.sh"):
        assert cmd in head
        assert os.access(os.path.join(ROOT, cmd), os.X_OK)
    with open(os.path.join(ROOT, ".ci", "run")) as f:
        assert "scripts/run_tests.sh" in f.read()


def test_requirements_are_pinned():
    for name in ("requirements.txt", "requirements-py38.txt"):
        with open(os.path.join(ROOT, name)) as f:
            lines = [ln.strip() for ln in f if ln.strip() and not ln.startswith("#")]
        assert lines
        assert all(re.match(r"^[A-Za-z0-9_.-]+==[0-9][\w.]*$", ln) for ln in lines), lines
