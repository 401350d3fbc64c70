#!/usr/bin/env python3
"""The `report` command: Table II, target checks and figures from recorded mission bags.

    scripts/report.py RUN_DIR [RUN_DIR | BAG ...] --out DIR
    scripts/report.py --edge-bag edge.bag --onboard-bag onboard.bag --out DIR

See src/paced5g_sim/README_report.md. Needs rosbag, numpy, matplotlib and PyYAML; the
workspace need not be built (the packages' Python is then imported from this checkout).
"""
import os
import sys

try:
    from paced5g_sim.report.cli import main
except ImportError:
    SRC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
    for pkg in ("paced5g_sim", "paced5g_msgs", "paced5g_control"):  # the report's own imports
        sys.path.insert(0, os.path.join(SRC, pkg, "src"))
    from paced5g_sim.report.cli import main

if __name__ == "__main__":
    sys.exit(main())
