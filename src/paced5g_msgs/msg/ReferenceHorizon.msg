# Reference trajectory x~^d over the MPC horizon, from the trajectory generator.
# header.stamp: the time (edge clock) at which points[0] is to be reached.
# Point i is to be reached at header.stamp + i * dt.
Header header
float64 dt                 # sample time Ts [s]
string shape               # name of the generating shape ("circle", "fast_circle", ...)
ReferencePoint[] points    # N+1 points
