# One tracked obstacle (a thrown ball) as the state estimator's ballistic Kalman filter knows it,
# predicted tau ahead to the instant a command made now lands (docs/interfaces.md, "Obstacles").
#
# Only state.active true is an obstacle to avoid: the track is confirmed (its predicted position
# is known within state_estimator/obstacles/activation_sigma) and its latest sample agreed with
# the filter. A track is "tentative" until then, "confirmed" after, and "ended" once (floor contact,
# a bounce, leaving the tracking volume, the source marking it inactive, no sample for
# obstacle_max_age): published that once with state.active false, then dropped.
uint32 id                  # i of the odometry's child_frame_id "obstacle_<i>" ("obstacle": 0)
PredictedState state       # p, v at state.measurement_stamp + state.tau (source clock); roll, pitch 0
float64 position_sigma     # std of the predicted position, the largest of the three axes [m]
float64 velocity_sigma     # std of the predicted velocity, the largest of the three axes [m/s]
string track               # "tentative", "confirmed" or "ended"
uint32 samples             # position samples the filter has taken since it (re)started
