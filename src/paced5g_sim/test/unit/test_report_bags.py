"""The report's bag reader on old layouts of MpcDiagnostics and on the /diagnostics counters.

rosbag decodes each message with the definition stored in the bag, so a bag recorded before
MpcDiagnostics lost its counters (and had geometry_msgs/Point[] predicted_positions) must read
as well as one recorded after (flat float64[] predicted_positions). Both layouts are generated
here from their text, independent of which one this workspace has built.
"""
import os

import pytest

rosbag = pytest.importorskip("rosbag")
rospy = pytest.importorskip("rospy")
dynamic = pytest.importorskip("genpy.dynamic")
diag_msgs = pytest.importorskip("diagnostic_msgs.msg")

from paced5g_sim.report import metrics as R  # noqa: E402

T0 = 1.7e9
SCALARS = """Header header
uint64 seq
string solver
string status
bool success
uint8 mode
uint32 iterations
float64 solve_time
float64 cost
float64 obstacle_violation
float64 min_obstacle_distance
float64 tau
float64 reference_offset
bool deadline_missed
"""
LAYOUTS = {
    "with counters": SCALARS + "geometry_msgs/Point[] predicted_positions\nstring[] counter_names\nuint64[] counter_values\n",
    "flat": SCALARS + "float64[] predicted_positions\n",
}
SEP = "\n" + "=" * 80 + "\n"
DEPS = (SEP + "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
        + SEP + "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n")


def _mpc_diagnostics_class(layout):
    return dynamic.generate_dynamic("paced5g_msgs/MpcDiagnostics", LAYOUTS[layout] + DEPS)["paced5g_msgs/MpcDiagnostics"]


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_solver_summary_reads_either_layout_of_mpc_diagnostics(tmp_path, layout):
    cls = _mpc_diagnostics_class(layout)
    path = str(tmp_path / "edge.bag")
    with rosbag.Bag(path, "w") as bag:
        for k in range(30):
            g = cls(seq=k + 1, solver="rti_hpipm", success=True, mode=0, solve_time=0.001 * (1 + k % 3),
                    deadline_missed=(k == 4), min_obstacle_distance=float("inf"))
            if k == 7:   # one fallback: no answer, the shifted plan (these layouts have no health field)
                g.mode, g.status, g.solver, g.success = 1, "optimizer_busy", "", False
            g.header.stamp = rospy.Time.from_sec(T0 + k / 30.0)
            bag.write("/mpc/diagnostics", g, g.header.stamp)
        for i, timeouts in enumerate(("0", "2")):   # cumulative counters at 1 Hz: the last message counts
            status = diag_msgs.DiagnosticStatus(name="mpc", values=[diag_msgs.KeyValue(key="stale_inputs", value="3"),
                                                                    diag_msgs.KeyValue(key="optimizer_timeout", value=timeouts),
                                                                    diag_msgs.KeyValue(key="optimizer_busy", value="0")])
            other = diag_msgs.DiagnosticStatus(name="trajectory_generator", values=[diag_msgs.KeyValue(key="a", value="1")])
            arr = diag_msgs.DiagnosticArray(status=[status, other])
            arr.header.stamp = rospy.Time.from_sec(T0 + 0.5 + i)
            bag.write("/diagnostics", arr, arr.header.stamp)
    run = R.load_run(str(tmp_path))
    s = R.solver_summary(run, window=(None, None))
    assert s["steps"] == 30 and s["deadline_missed"] == 1 and s["solver"] == "rti_hpipm"
    assert s["solve_time"]["p50"] == pytest.approx(0.002) and s["modes"] == {"optimal": 29, "shifted": 1}
    fb = R.fallback_summary(run, window=(None, None))
    assert (fb["steps"], fb["fallback"], dict(fb["causes"])) == (30, 1, {"busy": 1})
    assert not [w for w in run.warnings if "could not be converted" in w]
    assert run.get("diagnostics")["status"][0]["mpc"] == {"stale_inputs": "3", "optimizer_timeout": "0",
                                                          "optimizer_busy": "0"}
    assert R.node_counters(run) == {"mpc": {"stale_inputs": "3", "optimizer_timeout": "2"}}
    assert os.path.basename(run.bag_info[0]["path"]) == "edge.bag"
