"""Every launch argument is documented, so `roslaunch --ros-args` lists what each one does."""
import glob
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LAUNCH_FILES = sorted(glob.glob(os.path.join(ROOT, "src", "*", "launch", "*.launch")))


def test_there_are_launch_files():
    assert len(LAUNCH_FILES) >= 5


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=os.path.basename)
def test_every_declared_argument_has_a_doc(path):
    undocumented = []
    for arg in ET.parse(path).getroot().iter("arg"):
        if "value" in arg.attrib:   # an include's argument, documented where it is declared
            continue
        if not arg.get("doc", "").strip():
            undocumented.append(arg.get("name"))
    assert undocumented == [], "%s: arguments without doc=: %s" % (os.path.basename(path), undocumented)


def _ros_finds_the_workspace():
    """roslaunch resolves $(find ...): only where the workspace is on ROS_PACKAGE_PATH (env.sh)."""
    if shutil.which("roslaunch") is None or shutil.which("rospack") is None:
        return False
    return subprocess.run(["rospack", "find", "paced5g_tunnel"], stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL, timeout=60).returncode == 0


@pytest.mark.skipif(not _ros_finds_the_workspace(), reason="ROS does not see this workspace (source scripts/env.sh)")
@pytest.mark.parametrize("path", LAUNCH_FILES, ids=os.path.basename)
def test_roslaunch_lists_the_arguments_with_their_docs(path):
    out = subprocess.run(["roslaunch", "--ros-args", path], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, timeout=60)
    assert out.returncode == 0, out.stdout
    listed = [ln for ln in out.stdout.splitlines() if ln.startswith("  ")]
    assert listed, out.stdout
    assert all(":" in ln and ln.split(":", 1)[1].strip() for ln in listed), out.stdout
