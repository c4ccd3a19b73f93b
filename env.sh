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
# Keep DDS discovery on this machine unless the user asked otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
unset ROS_LOCALHOST_ONLY
# Compiled numba kernels of the simulator are cached here (first start compiles).
export NUMBA_CACHE_DIR=${NUMBA_CACHE_DIR:-$_acm_top/.cache/numba}
# Headless plots.
export MPLBACKEND=${MPLBACKEND:-Agg}
unset _acm_top
