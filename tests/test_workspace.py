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


def _tracked_text_files():
    import subprocess

    out = subprocess.run(["git", "ls-files", "src", "scripts", "docker", "k8s", "tests", "docs"], cwd=ROOT,
                         stdout=subprocess.PIPE, check=True, text=True).stdout.split()
    for rel in out:
        path = os.path.join(ROOT, rel)
        if os.path.isfile(path) and rel != "tests/test_workspace.py":
            with open(path, "rb") as f:
                data = f.read()
            if b"\0" not in data:
                yield rel, data.decode("utf-8", "replace")


def test_code_cites_only_the_repository_and_every_cited_section_exists():
    """Facts from outside live in docs/sources.md; citations name one of its sections."""
    with open(os.path.join(ROOT, "docs", "sources.md")) as f:
        sections = {m.group(1) for m in re.finditer(r"^## (\S+)", f.read(), re.M)}
    assert {"crazyflie", "delay"} <= sections
    cited, outside = set(), []
    for rel, text in _tracked_text_files():
        if re.search(r"facts\.md|shared/notes|\.\./shared/", text):
            outside.append(rel)
        cited.update((rel, a) for a in re.findall(r"docs/sources\.md#([\w-]+)", text))
    assert not outside, "cites a file outside the repository: %s" % outside
    assert len(cited) >= 5
    missing = sorted((rel, a) for rel, a in cited if a not in sections)
    assert not missing, "cited sections missing from docs/sources.md: %s" % missing
