# syntax=docker/dockerfile:1
# PACED-5G images, built from the top of the checkout (see docker/README.md):
#   docker build -f docker/Dockerfile --target edge    -t paced5g-edge:0.1.0    .
#   docker build -f docker/Dockerfile --target onboard -t paced5g-onboard:0.1.0 .
# edge: the six edge pods (ROS master, trajectory generator, state estimator, MPC, optimizer,
# UDP tunnel), the node chosen by the pod's command; onboard: the drone-side tunnel and the
# simulator. Debian 12 with Debian's own ROS 1 packages instead of ros:noetic:
#   docker build -f docker/Dockerfile --build-arg BASE_IMAGE=debian:bookworm --target edge ...
ARG BASE_IMAGE=ros:noetic-ros-base

# ---- deps: system packages resolved by rosdep from the package.xml files, the PyPI pins ----
FROM ${BASE_IMAGE} AS deps
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive
COPY docker/install_deps.sh /opt/paced5g/docker/install_deps.sh
COPY docker/rosdep/ /opt/paced5g/docker/rosdep/
WORKDIR /ws
# Manifests first, so a source change does not re-run rosdep.
COPY src/paced5g_msgs/package.xml src/paced5g_msgs/package.xml
COPY src/paced5g_control/package.xml src/paced5g_control/package.xml
COPY src/paced5g_tunnel/package.xml src/paced5g_tunnel/package.xml
COPY src/paced5g_sim/package.xml src/paced5g_sim/package.xml
RUN /opt/paced5g/docker/install_deps.sh build src \
 && apt-get update -qq && apt-get install -y -qq --no-install-recommends build-essential cmake \
 && rm -rf /var/lib/apt/lists/*
# The venv sees the system's ROS; the edge's PyPI packages (casadi) go into it in build-edge
# only, at requirements.txt's versions (the constraints file; docker/requirements-runtime.txt
# names what to take): the drone runs no solver.
COPY requirements.txt docker/requirements-runtime.txt /tmp/pip/
RUN python3 -m venv --system-site-packages /opt/paced5g/venv
ENV PATH=/opt/paced5g/venv/bin:$PATH

# ---- build: catkin into an install space, one per image (only that image's packages) ----
FROM deps AS build-edge
RUN /opt/paced5g/venv/bin/pip install --no-cache-dir -c /tmp/pip/requirements.txt -r /tmp/pip/requirements-runtime.txt
COPY src/ src/
COPY docker/catkin_install.sh /opt/paced5g/docker/catkin_install.sh
RUN /opt/paced5g/docker/catkin_install.sh "paced5g_msgs;paced5g_control;paced5g_tunnel"
# The optimizer's compiled solver, built once here so that the optimizer pod is ready in
# seconds instead of compiling at start, from the same parameter files the ConfigMap ships
# (the cache key covers them). Needs the precompile entry point paced5g_control.solver_build.
# The cache writes its libraries owner-only (root's here): the pods' user (uid 10001) must read
# them to copy and load them (docker/build.sh found the optimizer pod failing on exactly that).
RUN source /opt/paced5g/install/setup.bash \
 && python3 -m paced5g_control.solver_build --build /opt/paced5g/solver-cache \
      /opt/paced5g/install/share/paced5g_control/config/model.yaml \
      /opt/paced5g/install/share/paced5g_control/config/nmpc.yaml \
      /opt/paced5g/install/share/paced5g_control/config/optimizer.yaml \
 && chmod -R a+rX /opt/paced5g/solver-cache

FROM deps AS build-onboard
COPY src/ src/
COPY docker/catkin_install.sh /opt/paced5g/docker/catkin_install.sh
RUN /opt/paced5g/docker/catkin_install.sh "paced5g_msgs;paced5g_tunnel;paced5g_sim"

# ---- runtime: the base image, a plain user, the entrypoints; each image then installs the
# run-time dependencies of its own packages only (the same list its build stage whitelists) ----
FROM ${BASE_IMAGE} AS runtime
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive
COPY docker/install_deps.sh /opt/paced5g/docker/install_deps.sh
COPY docker/rosdep/ /opt/paced5g/docker/rosdep/
RUN useradd --uid 10001 --user-group --create-home --shell /usr/sbin/nologin paced5g
COPY docker/ros_entrypoint.sh /ros_entrypoint.sh
COPY docker/pod_entrypoint.sh /usr/local/bin/paced5g-pod
COPY docker/paced5g_probe.py /usr/local/bin/paced5g-probe
ENV PATH=/opt/paced5g/venv/bin:$PATH \
    PACED5G_OVERLAY=/opt/paced5g/install \
    ROS_HOME=/tmp/ros \
    PYTHONUNBUFFERED=1
WORKDIR /home/paced5g
ENTRYPOINT ["/ros_entrypoint.sh"]
CMD ["bash"]

FROM runtime AS edge
COPY src/paced5g_msgs/package.xml /tmp/pkgs/paced5g_msgs/package.xml
COPY src/paced5g_control/package.xml /tmp/pkgs/paced5g_control/package.xml
COPY src/paced5g_tunnel/package.xml /tmp/pkgs/paced5g_tunnel/package.xml
RUN /opt/paced5g/docker/install_deps.sh exec /tmp/pkgs && rm -rf /tmp/pkgs
COPY --from=build-edge /opt/paced5g/venv /opt/paced5g/venv
COPY --from=build-edge /opt/paced5g/install /opt/paced5g/install
COPY --from=build-edge /opt/paced5g/solver-cache /opt/paced5g/solver-cache
ENV PACED5G_SOLVER_CACHE=/opt/paced5g/solver-cache
USER 10001:10001
# The pod picks the node, e.g. (k8s/base/*.yaml):
#   /ros_entrypoint.sh /usr/local/bin/paced5g-pod --params FILE paced5g_control mpc
CMD ["roscore", "-p", "11311"]

FROM runtime AS onboard
COPY src/paced5g_msgs/package.xml /tmp/pkgs/paced5g_msgs/package.xml
COPY src/paced5g_tunnel/package.xml /tmp/pkgs/paced5g_tunnel/package.xml
COPY src/paced5g_sim/package.xml /tmp/pkgs/paced5g_sim/package.xml
# Not the keys of paced5g_sim's test bench (closed loop, mission runner, report; its package.xml
# groups them): the drone runs the tunnel and the simulator only.
RUN /opt/paced5g/docker/install_deps.sh --skip-keys "paced5g_control catkin rosbag python3-matplotlib" \
      exec /tmp/pkgs \
 && rm -rf /tmp/pkgs
COPY --from=build-onboard /opt/paced5g/venv /opt/paced5g/venv
COPY --from=build-onboard /opt/paced5g/install /opt/paced5g/install
USER 10001:10001
CMD ["roslaunch", "paced5g_sim", "onboard.launch"]
