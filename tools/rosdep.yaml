# rosdep rules of the workspace's Python dependencies that ros/rosdistro has no key for
# on Ubuntu 24.04, the platform of ROS 2 Jazzy (docs/setup.md, "rosdep"). Register the file
# once, then rosdep resolves every package.xml of src/:
#
#   echo "yaml file://$PWD/tools/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-acm.list
#   rosdep update && rosdep install --from-paths src --ignore-src -y
#
# Each rule installs the PyPI package tools/requirements.in names (versions: tools/constraints.txt).
# test/unit/test_package_deps.py checks that every key the packages use resolves here or in
# rosdistro, and that every key here is used.

# The mcap library (the bag writer's and readers' MCAP files); rosdistro has no key.
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]

# rosbags (rosbag2 layout, metadata.yaml, CDR), no ROS install needed; rosdistro has no key.
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]

# numba (the kernels, ahead of time at setup and JIT otherwise): rosdistro's python3-numba
# has rules for Ubuntu bionic and focal only.
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
