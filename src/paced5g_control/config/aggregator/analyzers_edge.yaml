# diagnostic_aggregator analyzers for the edge graph (control.launch aggregator:=true): the
# DiagnosticStatus names the edge nodes publish on `diagnostics` (paced5g_msgs.ros_diagnostics),
# grouped for rqt_robot_monitor. An expected status that stops arriving shows as stale after
# `timeout`: a dead pod is visible at a glance. Format: diagnostic_aggregator's GenericAnalyzer.
pub_rate: 1.0
base_path: ''
analyzers:
  edge:
    type: diagnostic_aggregator/AnalyzerGroup
    path: Edge
    analyzers:
      control:
        type: diagnostic_aggregator/GenericAnalyzer
        path: Control
        expected: [mpc, optimizer, state_estimator, trajectory_generator]
        timeout: 5.0
      tunnel:
        type: diagnostic_aggregator/GenericAnalyzer
        path: Tunnel
        expected: [udp_tunnel_edge]
        timeout: 5.0
      view:
        type: diagnostic_aggregator/GenericAnalyzer
        path: Live view
        startswith: [live_view]      # optional node: not expected
        timeout: 5.0
