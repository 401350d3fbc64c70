# diagnostic_aggregator analyzers for the onboard graph (the drone's PC; paced5g_sim onboard.launch
# aggregator:=true). Format: diagnostic_aggregator's GenericAnalyzer.
pub_rate: 1.0
base_path: ''
analyzers:
  onboard:
    type: diagnostic_aggregator/AnalyzerGroup
    path: Onboard
    analyzers:
      tunnel:
        type: diagnostic_aggregator/GenericAnalyzer
        path: Tunnel and failsafe
        expected: [udp_tunnel_onboard]
        timeout: 5.0
      mocap:
        type: diagnostic_aggregator/GenericAnalyzer
        path: Motion capture
        startswith: [mocap]          # one status per tracked object (real flights)
        timeout: 5.0
      driver:
        type: diagnostic_aggregator/GenericAnalyzer
        path: Crazyflie driver
        startswith: [cflib, crazyflie]
        timeout: 5.0
