# rosdep keys used in our package.xml files that Debian's python3-rosdep2 map lacks. Used only
# on a debian:bookworm image base (docker/install_deps.sh); Ubuntu uses rosdep's default sources.
python3-cryptography:
  debian: [python3-cryptography]
python3-matplotlib:
  debian: [python3-matplotlib]
python3-numpy:
  debian: [python3-numpy]
python3-pytest:
  debian: [python3-pytest]
python3-rospkg:
  debian: [python3-rospkg]
python3-setuptools:
  debian: [python3-setuptools]
python3-yaml:
  debian: [python3-yaml]
