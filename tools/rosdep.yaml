# rosdep keys that rosdep's own database (ros/rosdistro, rosdep/*.yaml) does not define; the
# package.xml files use them like any other key. Once, on a robot with ROS from apt:
#     echo "yaml file://$PWD/tools/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-s2l.list
#     rosdep update
# Versions are pinned in requirements/python.txt, which `make build` installs.
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-nidaqmx-pip:
  debian:
    pip:
      packages: [nidaqmx]
  ubuntu:
    pip:
      packages: [nidaqmx]
python3-pyarrow-pip:
  debian:
    pip:
      packages: [pyarrow]
  ubuntu:
    pip:
      packages: [pyarrow]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
