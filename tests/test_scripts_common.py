"""scripts/common.sh: a shell that sourced another checkout's env.sh does not leak it into this one.

Seen for real: a clone's test command, started from a shell that had sourced the first checkout's
scripts/env.sh, built the clone's src/ into the first checkout's build dir and ran its rostests
with both checkouts' packages on ROS_PACKAGE_PATH ("multiple files named [onboard.launch]").
"""
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHOW = ('. scripts/common.sh; for v in PACED5G_ROOT PACED5G_VENV PACED5G_BUILD PACED5G_DEVEL PACED5G_STATE '
        'ROS_PACKAGE_PATH PYTHONPATH CMAKE_PREFIX_PATH VIRTUAL_ENV PATH; do echo "$v=${!v-<unset>}"; done')


def _source(env):
    base = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin"}
    base.update(env)
    out = subprocess.run(["bash", "-c", SHOW], cwd=ROOT, env=base, check=True, stdout=subprocess.PIPE,
                         text=True).stdout
    return dict(line.split("=", 1) for line in out.splitlines())


def test_another_checkouts_paths_are_dropped(tmp_path):
    other = str(tmp_path / "other")
    got = _source({
        "PACED5G_ROOT": other, "PACED5G_VENV": other + "/.venv", "PACED5G_BUILD": other + "/build",
        "PACED5G_DEVEL": other + "/devel", "PACED5G_STATE": other + "/.paced5g", "VIRTUAL_ENV": other + "/.venv",
        "ROS_PACKAGE_PATH": other + "/src:/opt/ros/noetic/share",
        "PYTHONPATH": other + "/devel/lib/python3/dist-packages:/opt/ros/noetic/lib/python3/dist-packages",
        "CMAKE_PREFIX_PATH": other + "/devel",
        "PATH": other + "/.venv/bin:" + other + "/devel/bin:/usr/bin:/bin",
    })
    assert got["PACED5G_ROOT"] == ROOT
    for name, sub in (("VENV", ".venv"), ("BUILD", "build"), ("DEVEL", "devel"), ("STATE", ".paced5g")):
        assert got["PACED5G_" + name] == os.path.join(ROOT, sub)
    assert got["ROS_PACKAGE_PATH"] == "/opt/ros/noetic/share"
    assert got["PYTHONPATH"] == "/opt/ros/noetic/lib/python3/dist-packages"
    assert got["CMAKE_PREFIX_PATH"] == "<unset>"
    assert got["VIRTUAL_ENV"] == "<unset>"
    assert got["PATH"] == "/usr/bin:/bin"


def test_a_venv_outside_the_other_root_is_dropped_too(tmp_path):
    other, venv = str(tmp_path / "other"), str(tmp_path / "venvs" / "p5")
    got = _source({"PACED5G_ROOT": other, "PACED5G_VENV": venv, "VIRTUAL_ENV": venv,
                   "PATH": venv + "/bin:/usr/bin:/bin"})
    assert (got["PACED5G_VENV"], got["VIRTUAL_ENV"], got["PATH"]) == (os.path.join(ROOT, ".venv"), "<unset>", "/usr/bin:/bin")


def test_this_checkouts_own_overrides_stay(tmp_path):
    venv = str(tmp_path / "venv")
    got = _source({"PACED5G_VENV": venv, "ROS_PACKAGE_PATH": "/a:/b"})
    assert (got["PACED5G_ROOT"], got["PACED5G_VENV"], got["ROS_PACKAGE_PATH"]) == (ROOT, venv, "/a:/b")
    got = _source({"PACED5G_ROOT": ROOT, "PACED5G_BUILD": str(tmp_path / "b"), "PATH": ROOT + "/.venv/bin:/usr/bin"})
    assert (got["PACED5G_BUILD"], got["PATH"]) == (str(tmp_path / "b"), ROOT + "/.venv/bin:/usr/bin")
