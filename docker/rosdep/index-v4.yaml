%YAML 1.1
# An empty rosdistro index: on Debian every key comes from the yaml maps, none from a ROS distro.
---
distributions: {}
type: index
version: 4
