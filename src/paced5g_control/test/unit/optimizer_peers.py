#!/usr/bin/env python3
"""The two ends of optimizer/solve for test_optimizer_client.py, each a process of its own.

``optimizer_peers.py stub``: a stand-in optimizer node serving optimizer/solve (a fixed solved
answer); prints ``registered <wall time>`` once the master knows the service.
``optimizer_peers.py client``: the mpc's side, mpc_ros.OptimizerClient as the mpc node uses it:
waits for the service like the node (prints ``ready <wall time>``), then calls every Ts and prints
one JSON line per step: start time, how long the step's call took, the outcome.
"""
import json
import sys
import time

import rospy

from paced5g_control.mpc_ros import OptimizerClient
from paced5g_msgs.srv import SolveMpc, SolveMpcRequest, SolveMpcResponse

TS = 1.0 / 30.0
TIME_BUDGET = 0.025
ABANDON_AFTER = 0.5


def say(line):
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


def stub():
    rospy.init_node("optimizer", disable_signals=True)
    rospy.Service("optimizer/solve", SolveMpc, lambda req: SolveMpcResponse(solved=True, u=[0.3, 0.0, 0.0]))
    say("registered %.6f" % time.time())       # rospy.Service registers with the master before it returns
    rospy.spin()


def client():
    rospy.init_node("mpc", disable_signals=True)
    opt = OptimizerClient("optimizer/solve", ABANDON_AFTER)
    if not opt.wait(60.0, TS):
        say("not ready")
        return
    say("ready %.6f" % time.time())
    req = SolveMpcRequest()
    next_due = time.monotonic()
    while not rospy.is_shutdown():
        t0, m0 = time.time(), time.monotonic()
        out = opt.solve(req, TIME_BUDGET)
        say(json.dumps({"t": t0, "dt": time.monotonic() - m0, "status": out.status, "abandoned": out.abandoned,
                        "solved": bool(out.status == "ok" and out.value.solved)}))
        next_due += TS
        time.sleep(max(0.0, next_due - time.monotonic()))


if __name__ == "__main__":
    {"stub": stub, "client": client}[sys.argv[1]]()
