"""The simulator's bridge output (mocap.output transform | pose): occlusion windows, stamp jitter,
what a frame publishes, the messages both ends fill (no master), and the parameter checks."""
import math

import pytest

from paced5g_sim.mocap import Mocap, MocapParams
from paced5g_sim.mocap_odometry import MocapOdometry, MocapOdometryParams, OdometryOut
from paced5g_sim.scenario import Scenario
from paced5g_sim.sim import CrazyflieSim, load_config


def test_default_is_todays_odometry():
    cfg, _ = load_config()
    assert cfg.mocap.output == "odometry" and cfg.mocap.occlusions == []
    assert not CrazyflieSim(cfg).mocap.bridge


def test_occlusion_windows_on_scenario_time():
    m = Mocap(MocapParams(output="transform", occlusions=[[8.0, 0.1], [12.0, 0.1]]))
    assert m.bridge
    assert not m.occluded(None)              # before the scenario's origin
    assert [m.occluded(t) for t in (7.99, 8.0, 8.05, 8.0999, 8.1, 12.05, 12.2)] == \
        [False, True, True, True, False, True, False]


def test_stamp_jitter_std_and_clip():
    m = Mocap(MocapParams(output="transform", stamp_jitter=0.0005))
    e = [m.stamp_error() for _ in range(20000)]
    sd = math.sqrt(sum(x * x for x in e) / len(e))
    assert sd == pytest.approx(0.0005, rel=0.05)
    assert max(abs(x) for x in e) <= 0.0015 + 1e-12
    assert Mocap(MocapParams(stamp_jitter=0.0)).stamp_error() == 0.0


def test_bridge_poses_of_a_frame():
    m = Mocap(MocapParams(output="transform", occlusions=[[1.0, 0.1]]), names=("uav", "obstacle_0"))
    samples = {"uav": (True, (0.0, 1.0, 0.5), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
               "obstacle_0": (False, (1.0, 1.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))}
    poses = m.bridge_poses(samples, 0.5)
    assert [p[0] for p in poses] == ["uav"]       # an inactive ball is not seen
    assert poses[0][1] == (0.0, 1.0, 0.5)
    assert m.bridge_poses(samples, 1.05) == []    # occluded: nothing at all


def test_sim_frames_through_the_core_make_odometry():
    """The simulator's bridge frames, stamped with jitter, fed to the core as the node would:
    the UAV odometry exists from the second frame on and says where the simulated drone is."""
    cfg, _ = load_config(mismatch="nominal")
    cfg.mocap.output = "transform"
    sim = CrazyflieSim(cfg)
    core = MocapOdometry(MocapOdometryParams())
    outs = []
    while sim.t < 0.5:
        sim.step()
        if sim.mocap_due():
            for name, pos, q, err in sim.mocap.bridge_poses(sim.sample_mocap(), sim.scenario_time):
                w, x, y, z = q
                o = core.on_pose(sim.t + err, sim.t + 0.001, pos, (x, y, z, w))
                if o is not None and name == "uav":
                    outs.append(o)
    assert len(outs) >= 45
    assert outs[-1].position == pytest.approx(sim.quad.position, abs=0.002)
    assert max(abs(c) for o in outs for c in o.velocity) < 0.05   # on the floor, motors locked


def test_thrown_ball_through_the_core_with_occlusion():
    """A thrown ball of the simulator, as bridge frames with jitter and a 100 ms occlusion in its
    flight, fed to a ball instance at the node's 20 Hz poll: inactive before the throw and after
    it lands, active in flight with its velocity close to the truth, no spike after the occlusion."""
    cfg, _ = load_config(mismatch="nominal")
    cfg.mocap.output, cfg.mocap.occlusions = "transform", [[0.5, 0.1]]
    sc = Scenario.from_dict({"time_origin": "start", "obstacle": {"throws": [
        {"t": 0.2, "start": [0.0, -2.0, 1.0], "velocity": [0.0, 4.0, 3.0]}]}})
    sim = CrazyflieSim(cfg, sc)
    core = MocapOdometry(MocapOdometryParams(body="ball", acceleration_noise=0.2, init_velocity_sigma=10.0))
    log = []   # (t, OdometryOut, true velocity, truly active)
    next_poll = 0.0
    while sim.t < 1.6:
        sim.step()
        if sim.mocap_due():
            for name, pos, q, err in sim.mocap.bridge_poses(sim.sample_mocap(), sim.scenario_time):
                if name == "obstacle_0":
                    w, x, y, z = q
                    o = core.on_pose(sim.t + err, sim.t + 0.001, pos, (x, y, z, w))
                    if o is not None:
                        log.append((sim.t, o, sim.ball.velocity, sim.ball.active))
        if sim.t >= next_poll:
            o = core.poll(sim.t)
            next_poll += 0.025
            if o is not None:
                log.append((sim.t, o, sim.ball.velocity, sim.ball.active))
    flight = [(t, o, v) for t, o, v, a in log if o.active]
    assert all(a for _, o, _, a in log if o.active)                        # active only when thrown
    assert min(t for t, _, _ in flight) < 0.25                              # from the first poses on
    landed = max(t for t, o, v, a in log if a) if any(a for *_, a in log) else None
    assert landed is not None and any(not o.active and t > landed + 0.3 for t, o, _, _ in log)
    assert sum(1 for t, o, _, _ in log if not o.active and t < 0.2) >= 3    # inactive before the throw (20 Hz)
    errs = [math.dist(o.velocity, v) for t, o, v in flight if t > 0.3]
    after = [math.dist(o.velocity, v) for t, o, v in flight if 0.6 <= t < 0.9]
    assert max(errs) < 0.15 and after and max(after) < 0.15, (max(errs), after)


@pytest.mark.parametrize("bad", [{"output": "tf"}, {"stamp_jitter": 0.002}, {"occlusions": [[1.0]]},
                                 {"occlusions": [[1.0, 0.0]]}, {"occlusions": "soon"}])
def test_bad_mocap_params_are_refused(bad):
    with pytest.raises(ValueError):
        MocapParams.from_dict(bad)


def test_messages_both_ends():
    rospy = pytest.importorskip("rospy")
    from paced5g_sim import mocap_ros

    b = mocap_ros.BridgeOutputs("transform")
    assert mocap_ros.bridge_topic("transform", "obstacle_1") == "vicon/obstacle_1/obstacle_1"
    assert mocap_ros.bridge_topic("pose", "uav") == "mocap/uav/pose"
    msg = b.cls()
    msg.header.stamp = rospy.Time.from_sec(12.5)
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = 1.0, 2.0, 3.0
    msg.transform.rotation.w = 1.0
    assert mocap_ros.pose_of(msg) == (12.5, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0))
    pose = mocap_ros.MESSAGE_TYPES["pose"]()
    pose.pose.position.z, pose.pose.orientation.w = 0.5, 1.0
    assert mocap_ros.pose_of(pose)[1:] == ((0.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))

    odo = mocap_ros.new_odometry("uav")
    out = OdometryOut(3.0, "uav", (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0), (0.1, 0.2, 0.3), (1e-8, 2e-8, 3e-8), 1e-6,
                      [1.0, 0.5, 0.0, 0.5, 2.0, 0.0, 0.0, 0.0, 3.0], True)
    mocap_ros.fill_odometry(odo, out)
    assert odo.header.frame_id == "world" and odo.child_frame_id == "uav"
    assert (odo.twist.twist.linear.x, odo.twist.twist.linear.z) == (0.1, 0.3)
    assert odo.pose.covariance[0] == 1e-8 and odo.pose.covariance[35] == 1e-6
    assert odo.twist.covariance[1] == 0.5 and odo.twist.covariance[6] == 0.5 and odo.twist.covariance[14] == 3.0
    mocap_ros.fill_odometry(odo, out._replace(active=False, child="obstacle_0"))
    assert odo.pose.covariance[0] == -1.0 and odo.child_frame_id == "obstacle_0"
