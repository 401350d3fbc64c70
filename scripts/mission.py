"""Mission runner (placeholder until the simulator, tunnel and system land).

Runs what exists: a private ROS master, the trajectory generator, a rosbag recording, and a
report of the recorded reference. The full mission replaces the body of ``main``.
"""
import argparse
import os
import subprocess
import sys

import rosbag

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "mission"))
    ap.add_argument("--duration", type=float, default=3.0)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:11399")
    bag = os.path.join(args.out, "reference.bag")
    master = subprocess.Popen(["roscore", "-p", "11399"], env=env, stdout=subprocess.DEVNULL)
    procs = [master]
    try:
        subprocess.run(["python", "-c", "import rosgraph,time\nwhile not rosgraph.is_master_online(): time.sleep(0.1)"],
                       env=env, check=True, timeout=30)
        procs.append(subprocess.Popen(["rosparam", "load", os.path.join(ROOT, "src/paced5g_control/config/trajectory.yaml")], env=env))
        procs[-1].wait()
        procs.append(subprocess.Popen([os.path.join(ROOT, "src/paced5g_control/nodes/trajectory_generator")], env=env))
        rec = subprocess.Popen(["rosbag", "record", "-O", bag, "--duration=%g" % args.duration, "/reference"],
                               env=env, stdout=subprocess.DEVNULL)
        print("[mission] recording %.0f s of /reference ..." % args.duration, flush=True)
        rec.wait(timeout=args.duration + 30)
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
    n = 0
    with rosbag.Bag(bag) as b:
        for _, msg, _ in b.read_messages(topics=["/reference"]):
            n += 1
            last = msg
    report = os.path.join(args.out, "report.md")
    with open(report, "w") as f:
        f.write("# PACED-5G mission report (placeholder)\n\n")
        f.write("Recorded %d reference horizons of %d points (shape %s) in %s.\n" % (n, len(last.points), last.shape, bag))
    print(report)
    return 0 if n > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
