

def test_rotate_to_world_matches_the_zyx_matrix_and_inverts():
    import math
    import random

    from paced5g_msgs.rotations import euler_zyx_to_quaternion, rotate_to_body, rotate_to_world
    rng = random.Random(3)
    for _ in range(200):
        roll, pitch, yaw = rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-3.1, 3.1)
        q = euler_zyx_to_quaternion(roll, pitch, yaw)
        v = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3))
        cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                                  math.cos(yaw), math.sin(yaw))
        R = ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
             (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
             (-sp, cp * sr, cp * cr))
        expect = [sum(R[i][k] * v[k] for k in range(3)) for i in range(3)]
        got = rotate_to_world(*q, v)
        assert max(abs(a - b) for a, b in zip(got, expect)) < 1e-12
        back = rotate_to_body(*q, got)
        assert max(abs(a - b) for a, b in zip(back, v)) < 1e-12
    # a yaw of +90 deg turns body x into world y
    q = euler_zyx_to_quaternion(0.0, 0.0, math.pi / 2)
    assert max(abs(a - b) for a, b in zip(rotate_to_world(*q, (1.0, 0.0, 0.0)), (0.0, 1.0, 0.0))) < 1e-12
