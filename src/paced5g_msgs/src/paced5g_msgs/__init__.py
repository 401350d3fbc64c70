"""paced5g_msgs: the messages (generated ``msg``/``srv``) and the plain-Python conventions that go
with them, the bottom of the workspace: every other package may import these, they import none.

- :mod:`paced5g_msgs.modes`: ControlStamped.mode values (checked against the .msg by a test);
- :mod:`paced5g_msgs.crazyflie_cmd`: the crazyflie_ros ``cmd_vel`` convention and Förster's thrust map;
- :mod:`paced5g_msgs.rotations`: the one quaternion <-> ZYX Euler conversion;
- :mod:`paced5g_msgs.params`: the one way YAML parameter mappings become typed dataclasses.
"""
