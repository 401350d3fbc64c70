"""The real-flight set-up as far as it can be checked without hardware or GitHub.

- catkin_ws.repos: vcstool's own parser reads it, every version is a 40-hex commit, the README
  lists the same commits;
- the README's set-up lines are the script's (scripts/real_flight_setup.sh --print);
- ``vcs import --recursive`` fills a submodule that a plain import leaves empty (local git
  repositories made here, the layout of crazyflie_ros and its crazyflie_cpp);
- onboard.launch resolved by roslaunch's loader: each driver's cmd_vel is the one the tunnel
  publishes, at the root and inside a namespace (crazyflie_ros: a stub crazyflie_driver package
  with upstream's server launch, since the real one is not built here).
"""
import os
import re
import shutil
import subprocess
import sys
import textwrap

import pytest
import yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "..", ".."))
REPOS = os.path.join(ROOT, "catkin_ws.repos")
SCRIPT = os.path.join(ROOT, "scripts", "real_flight_setup.sh")


def readme_section():
    with open(os.path.join(ROOT, "README.md")) as f:
        text = f.read()
    start = text.index("\n## Real flights\n")
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def bash_blocks(text):
    return re.findall(r"```bash\n(.*?)```", text, re.S)


def command_lines(block):
    """The block's commands: comments and trailing comments removed, continuation lines joined."""
    out = []
    for line in block.replace("\\\n", " ").splitlines():
        cmd = re.sub(r"\s+#.*$", "", line).strip()
        if cmd and not cmd.startswith("#"):
            out.append(re.sub(r"\s+", " ", cmd))
    return out


def load_repos():
    with open(REPOS) as f:
        return yaml.safe_load(f)["repositories"]


def test_every_repository_is_pinned_to_a_commit_on_github():
    repos = load_repos()
    assert set(repos) == {"crazyflie_ros", "vicon_bridge", "mocap_optitrack"}
    for name, spec in repos.items():
        assert re.fullmatch(r"[0-9a-f]{40}", spec["version"]), (name, spec["version"])
        assert re.fullmatch(r"https://github\.com/[\w.-]+/%s\.git" % re.escape(name), spec["url"]), spec["url"]


def test_vcstool_parses_the_file():
    imp = pytest.importorskip("vcstool.commands.import_")
    with open(REPOS) as f:
        parsed = imp.get_repositories(f)
    assert {os.path.basename(k) for k in parsed} == set(load_repos())
    assert all(r["type"] == "git" for r in parsed.values())


def test_the_readme_names_each_pinned_commit_and_the_setup_steps():
    text = readme_section()
    for name, spec in load_repos().items():
        assert spec["version"] in text, name
    for must in ("vcs import --recursive src < catkin_ws.repos", "rosdep install --from-paths src --ignore-src -y",
                 "roslaunch paced5g_sim onboard.launch driver:=cflib", "Pre-flight checklist", "failsafe:cut"):
        assert must in text, must


def test_the_readme_setup_lines_are_the_scripts():
    printed = subprocess.run(["bash", SCRIPT, "--print"], stdout=subprocess.PIPE, text=True, timeout=30,
                             check=True).stdout.splitlines()
    blocks = [command_lines(b) for b in bash_blocks(readme_section())]
    setup = [b for b in blocks if any(line.startswith("vcs import") for line in b)]
    assert len(setup) == 1
    assert setup[0] == printed
    assert "vcs import --recursive src < catkin_ws.repos" in printed
    assert subprocess.run(["bash", SCRIPT, "--bogus"], stderr=subprocess.DEVNULL, timeout=30).returncode == 2


def test_the_readme_launch_lines_use_only_declared_arguments():
    import xml.etree.ElementTree as ET

    launch = os.path.join(ROOT, "src", "paced5g_sim", "launch", "onboard.launch")
    declared = {a.get("name") for a in ET.parse(launch).getroot().iter("arg") if "value" not in a.attrib}
    used = []
    for block in bash_blocks(readme_section()):
        for line in command_lines(block):
            if line.startswith("roslaunch paced5g_sim onboard.launch"):
                used += [w.split(":=")[0] for w in line.split()[3:] if ":=" in w]
    assert used and set(used) <= declared, set(used) - declared


# ---- vcs import --recursive --------------------------------------------------------------------

def git(cwd, *args):
    env = dict(os.environ, GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@t", GIT_COMMITTER_NAME="t",
               GIT_COMMITTER_EMAIL="t@t", GIT_CONFIG_GLOBAL=os.devnull, GIT_CONFIG_NOSYSTEM="1",
               GIT_CONFIG_COUNT="1", GIT_CONFIG_KEY_0="protocol.file.allow", GIT_CONFIG_VALUE_0="always")
    return subprocess.run(["git", *args], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=60, check=True).stdout.strip()


def vcs_import(tmp, repos_file, target, recursive):
    args = [shutil.which("vcs"), "import", "--input", repos_file] + (["--recursive"] if recursive else []) + [target]
    env = dict(os.environ, GIT_CONFIG_GLOBAL=os.devnull, GIT_CONFIG_NOSYSTEM="1", GIT_CONFIG_COUNT="1",
               GIT_CONFIG_KEY_0="protocol.file.allow", GIT_CONFIG_VALUE_0="always")
    return subprocess.run(args, cwd=tmp, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=120)


@pytest.mark.skipif(shutil.which("vcs") is None or shutil.which("git") is None, reason="vcstool or git missing")
def test_recursive_import_fills_the_submodule_a_plain_import_leaves_empty(tmp_path):
    tmp = str(tmp_path)
    cpp = os.path.join(tmp, "crazyflie_cpp")
    os.makedirs(cpp)
    git(cpp, "init", "-q")
    with open(os.path.join(cpp, "CMakeLists.txt"), "w") as f:
        f.write("project(crazyflie_cpp)\n")
    git(cpp, "add", ".")
    git(cpp, "commit", "-q", "-m", "cpp")
    ros = os.path.join(tmp, "crazyflie_ros")
    os.makedirs(ros)
    git(ros, "init", "-q")
    git(ros, "submodule", "add", "-q", cpp, "crazyflie_cpp")
    git(ros, "commit", "-q", "-m", "with submodule")
    pinned = git(ros, "rev-parse", "HEAD")
    git(ros, "commit", "-q", "--allow-empty", "-m", "a later commit the pin must not take")
    repos_file = os.path.join(tmp, "test.repos")
    with open(repos_file, "w") as f:
        yaml.safe_dump({"repositories": {"crazyflie_ros": {"type": "git", "url": "file://" + ros,
                                                           "version": pinned}}}, f)
    for recursive, target in ((False, "plain"), (True, "recursive")):
        os.makedirs(os.path.join(tmp, target))
        out = vcs_import(tmp, repos_file, target, recursive)
        assert out.returncode == 0, out.stdout
        sub = os.path.join(tmp, target, "crazyflie_ros", "crazyflie_cpp")
        assert git(os.path.join(tmp, target, "crazyflie_ros"), "rev-parse", "HEAD") == pinned
        assert os.path.isfile(os.path.join(sub, "CMakeLists.txt")) == recursive, (target, os.listdir(sub))


# ---- the drivers' cmd_vel in onboard.launch ------------------------------------------------------

STUB_SERVER_LAUNCH = """<?xml version="1.0"?>
<launch>
  <node pkg="crazyflie_driver" type="crazyflie_server" name="crazyflie_server" output="screen">
  </node>
</launch>
"""

RESOLVE = textwrap.dedent("""
    import json, sys
    import roslaunch.config, rosgraph.names as names
    cfg = roslaunch.config.load_config_default([], None, roslaunch_strs=[sys.argv[1]], verbose=False)
    nodes = [dict(type=n.type, ns=n.namespace, name=n.name) for n in cfg.nodes]
    params = {k: v.value for k, v in cfg.params.items() if not isinstance(v.value, (bytes, bytearray))}
    print(json.dumps(dict(nodes=nodes, params=params), default=str))
""")


def resolve(tmp, driver, group_ns, ns_arg):
    """(nodes, params) of onboard.launch with that driver, included inside <group ns=group_ns>."""
    stub = os.path.join(tmp, "stub", "crazyflie_driver")
    os.makedirs(os.path.join(stub, "launch"), exist_ok=True)
    with open(os.path.join(stub, "package.xml"), "w") as f:
        f.write('<package format="2"><name>crazyflie_driver</name><version>0.0.0</version><description>stub'
                '</description><maintainer email="t@t">t</maintainer><license>MIT</license>'
                '<buildtool_depend>catkin</buildtool_depend></package>')
    with open(os.path.join(stub, "launch", "crazyflie_server.launch"), "w") as f:
        f.write(STUB_SERVER_LAUNCH)
    launch = os.path.join(ROOT, "src", "paced5g_sim", "launch", "onboard.launch")
    ns_attr = ' ns="%s"' % group_ns if group_ns else ""
    xml = ('<launch><group%s><include file="%s"><arg name="driver" value="%s"/><arg name="ns" value="%s"/>'
           '<arg name="uri" value="fake://test"/><arg name="mocap" value="transform"/>'
           '</include></group></launch>' % (ns_attr, launch, driver, ns_arg))
    env = dict(os.environ, ROS_PACKAGE_PATH=os.path.join(tmp, "stub") + os.pathsep + os.environ.get("ROS_PACKAGE_PATH", ""))
    out = subprocess.run([sys.executable, "-c", RESOLVE, xml], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, timeout=120)
    assert out.returncode == 0, out.stdout
    import json

    data = json.loads(out.stdout.strip().splitlines()[-1])
    return {n["type"]: n for n in data["nodes"]}, data["params"]


def resolve_in(name, ns):
    """A topic name as a node in namespace ``ns`` resolves it (no remappings in these launches)."""
    from rosgraph.names import ns_join

    return name if name.startswith("/") else ns_join(ns, name)


def tunnel_cmd_vel(nodes, params):
    t = nodes["udp_tunnel"]
    return resolve_in(params[t["ns"] + "udp_tunnel/cmd_vel_topic"], t["ns"])


@pytest.mark.parametrize("group_ns", ["", "cf1", "lab/cf2"])
def test_crazyflie_ros_subscribes_the_tunnels_cmd_vel(tmp_path, group_ns):
    pytest.importorskip("roslaunch")
    nodes, params = resolve(str(tmp_path), "crazyflie", group_ns, group_ns)
    server, add = nodes["crazyflie_server"], nodes["crazyflie_add"]
    assert server["ns"] == "/" and add["ns"] == "/"       # crazyflie_ros's layout: at the root
    tf_prefix = params["/crazyflie_add/tf_prefix"]
    assert tf_prefix == group_ns
    # crazyflie_server.cpp: n.subscribe(m_tf_prefix + "/cmd_vel") on the node's global handle
    subscribed = resolve_in(tf_prefix + "/cmd_vel", server["ns"])
    assert subscribed == tunnel_cmd_vel(nodes, params) == "/" + "/".join(filter(None, [group_ns, "cmd_vel"]))
    assert params["/crazyflie_add/uri"] == "fake://test"


@pytest.mark.parametrize("group_ns", ["", "cf1"])
def test_cflib_driver_subscribes_the_tunnels_cmd_vel_and_gets_its_parameters(tmp_path, group_ns):
    pytest.importorskip("roslaunch")
    from paced5g_sim.cflib_link import CflibDriverParams

    nodes, params = resolve(str(tmp_path), "cflib", group_ns, "")
    node = nodes["cflib_driver"]
    assert "crazyflie_server" not in nodes and "crazyflie_sim" not in nodes
    assert resolve_in("cmd_vel", node["ns"]) == tunnel_cmd_vel(nodes, params) == node["ns"] + "cmd_vel"
    assert resolve_in("arbiter/mode", node["ns"]) == resolve_in("arbiter/mode", nodes["udp_tunnel"]["ns"])
    prefix = node["ns"] + "cflib_driver/"
    mine = {k[len(prefix):]: v for k, v in params.items() if k.startswith(prefix)}
    p = CflibDriverParams.from_dict(mine)        # every key the launch sets is a known one
    assert p.uri == "fake://test" and p.stop_after == CflibDriverParams().stop_after
