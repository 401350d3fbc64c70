# Every obstacle track of the state estimator (obstacles/predicted_state), made with the UAV's
# prediction of the same instant. header.stamp: edge time it was made; frame_id "world".
# Sent with every UAV prediction while any track is tentative or confirmed (or has just ended);
# with none, once when that became so and then every state_estimator/obstacle_keepalive.
# An empty array: no obstacle.
Header header
PredictedObstacle[] obstacles
