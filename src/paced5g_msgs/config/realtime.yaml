# Real-time settings of the edge's control-path processes (paced5g_msgs/realtime.py, RealtimeParams),
# read by relative name (`realtime`, like master_watch) by the mpc, the optimizer and the other
# nodes of the 30 Hz path. Loaded at the launch root by paced5g_control's control.launch and
# paced5g_tunnel's tunnel.launch, and by their pods (k8s/README.md, "Real-time settings").
realtime:
  priority: 20          # SCHED_FIFO priority of the control-path threads where the process may have it
                        # (root, CAP_SYS_NICE or RLIMIT_RTPRIO); refused: one warning, normal priority.
                        # 0: normal scheduling
  gc_freeze: true       # after start-up: gc.freeze() and a higher young-generation threshold
  gc_threshold: 50000   # allocations between two young-generation collections (Python's default 700)
