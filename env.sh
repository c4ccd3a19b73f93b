# Source this file (". env.sh") to use the ACM workspace from a shell: it
# prepares ROS 2 Jazzy from the project's venv and the built workspace.
# Created by tools/setup.sh's build; run `make setup` first on a fresh clone.
_acm_top=$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)
if [ ! -f "$_acm_top/install/setup.bash" ]; then
  echo "env.sh: $_acm_top/install/setup.bash is missing; run 'make setup' first" >&2
  return 1 2>/dev/null || exit 1
fi
# colcon's setup scripts read unset variables: allow that while sourcing them.
case $- in *u*) _acm_nounset=1; set +u ;; *) _acm_nounset= ;; esac
# shellcheck disable=SC1091
source "$_acm_top/install/setup.bash"
[ -n "$_acm_nounset" ] && set -u
unset _acm_nounset
export ROS_DISTRO=jazzy
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
# Keep DDS on this machine: Fast DDS with UDP on the loopback interface only and shared
# memory (the profile decides, so the rmw's own range stays at SYSTEM_DEFAULT). For a graph
# over several machines: ACM_DDS_LOCALHOST=0 before sourcing (docs/setup.md).
if [ "${ACM_DDS_LOCALHOST:-1}" = 1 ]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="$_acm_top/src/acm_graph/config/fastdds_localhost.xml"
  export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
  # The profile's history memory policies apply (the rmw's own defaults restated there, and
  # readers that free a refused oversized sample: the profile's notes, issue 29).
  export RMW_FASTRTPS_USE_QOS_FROM_XML=1
else
  export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-SUBNET}
  unset RMW_FASTRTPS_USE_QOS_FROM_XML  # (without the profile: Fast DDS's fixed-size defaults)
fi
unset ROS_LOCALHOST_ONLY
# Compiled numba kernels of the simulator are cached here (first start compiles).
export NUMBA_CACHE_DIR=${NUMBA_CACHE_DIR:-$_acm_top/.cache/numba}
# Headless plots.
export MPLBACKEND=${MPLBACKEND:-Agg}
unset _acm_top
