"""The mission report: paper Table II, the targets and the figures from recorded bags alone.

Split by concern (each module imports only those above it in this list):

- ``timeseries``: metrics on plain numpy arrays (no ROS, no bags)
- ``loop``: the edge's real-time loop on plain data: fallback steps and their causes, the edge's CPU
- ``bags``: reading a rosbag into numpy series, topics from :mod:`paced5g_sim.topics`
- ``link``: the link emulator's true delays from link.json
- ``run``: a run directory, its run.yaml metadata and what is guessed when it is missing
- ``metrics``: the metrics API on a run (what the report, the benchmarks and the integration tests
  call; the exact latency from the run's timing marks through paced5g_control.latency)
- ``targets``: the paper's numbers and the issue's targets, and their checks
- ``figures``: the PNG figures (matplotlib, imported only when figures are drawn)
- ``markdown``: the report's sections; ``build``: one report from many runs; ``cli``: ``main``

Nothing is re-exported here, so importing one module does not import the others.
"""
