"""scripts/packages.sh, env.sh and fresh_machine.sh: what a new user on a minimal machine is told.

Issue #18: on a bare Debian 12, set-up went as far as catkin_make and stopped at CMake's "unable to
find a build program" (no compiler, no make), and every rostest then failed with "Unable to contact
my own server" (the hostname did not resolve). The set-up must install the compilers, and say
which package is missing when it cannot; runs on one machine must use loopback. The checks run
against stand-ins for id, dpkg-query, apt-get and apt-cache on a PATH of their own, so nothing
here installs anything.
"""
import os
import re
import shutil
import signal
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = os.path.join(ROOT, "scripts", "packages.sh")


def _stubs(tmp_path, **scripts):
    """A PATH directory holding grep, cat, seq and the given stand-ins (name -> shell body)."""
    d = tmp_path / "bin"
    d.mkdir()
    for tool in ("grep", "cat", "seq"):
        os.symlink(subprocess.run(["bash", "-c", "command -v " + tool], stdout=subprocess.PIPE, text=True,
                                  check=True).stdout.strip(), str(d / tool))
    for name, body in scripts.items():
        p = d / name.replace("_", "-")
        p.write_text("#!/bin/bash\n" + body + "\n")
        p.chmod(0o755)
    return str(d)


def _run(path, snippet):
    """Source packages.sh in a bash that sees only `path`, run `snippet`: (exit code, its output)."""
    r = subprocess.run(["/bin/bash", "-c", 'set -o pipefail; . "$1"; ' + snippet, "t", PACKAGES], env={"PATH": path},
                       capture_output=True, text=True)
    return r.returncode, r.stdout + r.stderr


def test_a_missing_compiler_is_named_with_its_package(tmp_path):
    path = _stubs(tmp_path, make="true")
    rc, out = _run(path, "p5_require_tools make:make gcc:gcc g++:g++")
    assert rc == 1
    assert "missing tools: gcc (package gcc) g++ (package g++)" in out
    assert "apt-get install gcc g++" in out and "make (package" not in out
    assert _run(path, "p5_require_tools make:make")[0] == 0


def test_only_packages_dpkg_lists_as_installed_count_as_present(tmp_path):
    path = _stubs(tmp_path, dpkg_query='[ "$3" = make ] && echo "install ok installed"; '
                                       '[ "$3" = cmake ] && echo "deinstall ok config-files"; true')
    rc, out = _run(path, 'echo "[$(p5_missing_packages gcc make cmake)]"')
    assert (rc, out.strip()) == (0, "[gcc cmake]")


def test_not_root_and_no_sudo_says_what_to_install(tmp_path):
    calls = tmp_path / "apt-calls"
    path = _stubs(tmp_path, id="echo 1000", apt_get='echo "$*" >> %s; exit 0' % calls)
    rc, out = _run(path, "p5_apt_install gcc make")
    assert rc == 1
    assert "missing packages: gcc make" in out and "not root and no sudo" in out
    assert "apt-get install gcc make" in out
    assert not calls.exists(), "apt-get must not be tried without the rights to install"


def test_a_package_apt_cannot_install_is_named(tmp_path):
    # root, but gcc has no candidate (no network and no lists, or pinned away as --without does);
    # make's long policy (a version table) must not read as none under set-up's pipefail
    path = _stubs(tmp_path, id="echo 0", apt_get='[ "$1" = update ] && exit 100; exit 100',
                  apt_cache='if [ "$2" = gcc ]; then echo "  Candidate: (none)"; '
                            'else echo "  Candidate: 4.2-1"; seq 200000; fi')
    rc, out = _run(path, "p5_apt_install make gcc")
    assert rc == 1
    assert "apt-get update failed" in out
    assert "no installation candidate for: gcc (" in out and "candidate for: make" not in out


def test_an_install_that_works_returns_zero(tmp_path):
    calls = tmp_path / "apt-calls"
    path = _stubs(tmp_path, id="echo 0", apt_get='echo "$*" >> %s' % calls)
    assert _run(path, "p5_apt_install gcc")[0] == 0
    assert calls.read_text().splitlines() == ["update -qq", "install -y -qq --no-install-recommends gcc"]


def _lists():
    """The shell variables packages.sh defines, as word lists."""
    out = subprocess.run(["bash", "-c", '. "$1"; for v in ${!P5_@}; do echo "$v=${!v}" | tr "\\n" " "; echo; done',
                          "t", PACKAGES], stdout=subprocess.PIPE, text=True, check=True).stdout
    return {k: v.split() for k, v in (line.split("=", 1) for line in out.splitlines() if line)}


@pytest.mark.parametrize("branch", ["debian12", "noetic"])
def test_each_branch_installs_the_compilers_and_every_checked_tools_package(branch):
    lists = _lists()
    apt, tools = lists["P5_APT_" + branch], lists["P5_TOOLS_" + branch]
    assert {"gcc", "g++", "make", "cmake", "python3", "python3-venv"} <= set(apt)
    for tp in tools:
        tool, pkg = tp.split(":")
        # a tool's package is on the list, or is pulled in by one that is (catkin by ros-base)
        assert pkg in apt or (branch == "noetic" and pkg.startswith("ros-noetic-")), (tool, pkg)
    assert lists["P5_APT_TESTS_" + branch]


def _env(extra):
    base = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin"}
    base.update(extra)
    r = subprocess.run(["bash", "-c", '. scripts/env.sh; echo "${ROS_IP-<unset>} ${ROS_HOSTNAME-<unset>}"'],
                       cwd=ROOT, env=base, stdout=subprocess.PIPE, text=True, check=True)
    return r.stdout.split()


@pytest.mark.skipif(not os.path.exists(os.path.join(ROOT, "devel", "setup.bash")), reason="workspace not built")
def test_env_sh_uses_loopback_unless_the_user_chose_an_address():
    assert _env({}) == ["127.0.0.1", "<unset>"]
    assert _env({"ROS_HOSTNAME": "drone-pc"}) == ["<unset>", "drone-pc"]
    assert _env({"ROS_IP": "192.0.2.7"}) == ["192.0.2.7", "<unset>"]
    assert _env({"ROS_HOSTNAME": ""}) == ["127.0.0.1", "<unset>"]


def test_the_fresh_machine_check_skips_clearly_where_no_chroot_can_be_made(tmp_path):
    stub = tmp_path / "bin"
    stub.mkdir()
    (stub / "id").write_text("#!/bin/sh\necho 1000\n")
    (stub / "id").chmod(0o755)
    results = tmp_path / "results"
    r = subprocess.run(["bash", os.path.join(ROOT, "scripts", "fresh_machine.sh"), "--results", str(results)],
                       env={"PATH": "%s:/usr/bin:/bin" % stub, "HOME": str(tmp_path)},
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert r.returncode == 0, r.stdout
    assert "SKIPPED: not root" in r.stdout
    xml = (results / "fresh_machine_bookworm.xml").read_text()
    assert re.search(r'<testcase classname="fresh_machine" name="bookworm"><skipped message="not root', xml)


def test_the_fresh_machine_check_refuses_unknown_options():
    r = subprocess.run(["bash", os.path.join(ROOT, "scripts", "fresh_machine.sh"), "--bogus"],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert r.returncode == 2 and "Usage" in r.stdout


def _lock_is_ours(lock, wrap=()):
    """Run fresh_machine.sh's lock_is_ours on `lock` (under `wrap`, e.g. flock): True or False."""
    script = os.path.join(ROOT, "scripts", "fresh_machine.sh")
    snippet = ('LOCK="$1"; eval "$(sed -n \'/^lock_is_ours()/,/^}/p\' "$2")"; '
               'if lock_is_ours; then echo ours; else echo not; fi')
    out = subprocess.run([*wrap, "bash", "-c", snippet, "t", lock, script], stdout=subprocess.PIPE, text=True,
                         check=True).stdout.split()
    return out == ["ours"]


@pytest.mark.skipif(not os.path.exists("/proc/locks") or shutil.which("flock") is None, reason="no flock or /proc/locks")
def test_the_flight_lock_is_not_taken_twice_when_the_test_command_holds_it(tmp_path):
    lock = str(tmp_path / "flight.lock")
    open(lock, "w").close()
    assert _lock_is_ours(lock, ("flock", lock)), "held by an ancestor: waiting would wait for ourselves"
    assert not _lock_is_ours(lock)
    other = subprocess.Popen(["flock", lock, "-c", "echo held; exec sleep 60"], stdout=subprocess.PIPE, text=True,
                             start_new_session=True)   # its group: flock and the sleep that inherits the lock
    try:
        assert other.stdout.readline().strip() == "held"
        assert not _lock_is_ours(lock), "held by another process: wait for it"
    finally:
        os.killpg(other.pid, signal.SIGKILL)
        other.wait()
        other.stdout.close()
