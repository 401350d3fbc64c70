# The live view (paced5g_control/live_view, off unless control.launch live_view:=true): the plan,
# the reference, the obstacles with their r_s + r_d spheres and the drone, for rviz
# (rviz/paced5g.rviz), at a rate far below the control path's.
live_view:
  publish_rate: 10.0    # [Hz] paths, markers and the world -> uav transform
  max_age: 1.0          # [s] an input older than this is drawn empty (its node stopped)
  frame_id: world
  child_frame_id: uav
