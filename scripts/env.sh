# Source me: `source scripts/env.sh` gives this shell ROS 2 Jazzy, the built workspace and
# DDS kept on this machine, like `source install/setup.bash` on a ROS install. Bootstraps
# what is missing first.
_rfid_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The setup files of colcon and venv read unset variables: allow that while sourcing them,
# and give the caller back its own shell options.
case $- in *u*) _rfid_nounset=1; set +u ;; *) _rfid_nounset=0 ;; esac
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
if [ "$ROS_AUTOMATIC_DISCOVERY_RANGE" != "LOCALHOST" ]; then
  echo "[env] ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE: DDS may leave this machine" >&2
fi
"$_rfid_root/scripts/bootstrap.sh" || { [ "$_rfid_nounset" = 1 ] && set -u; return 1 2>/dev/null || exit 1; }
if ! { [ "${ROS_DISTRO:-}" = "jazzy" ] && python3 -c 'import rclpy' >/dev/null 2>&1; }; then
  _rfid_venv="${RFID_VENV:-$_rfid_root/.venv}"
  # shellcheck disable=SC1091
  source "$_rfid_venv/bin/activate"
  # shellcheck disable=SC1091
  source "$_rfid_root/install/local_setup.bash"
  # local_setup.bash puts only the workspace on AMENT_PREFIX_PATH; rclpy finds its
  # middleware (rmw_fastrtps_cpp) through the venv prefix, so it must stay there too.
  case ":${AMENT_PREFIX_PATH:-}:" in
    *":$_rfid_venv:"*) ;;
    *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$_rfid_venv" ;;
  esac
  unset _rfid_venv
else
  # shellcheck disable=SC1091
  source "$_rfid_root/install/local_setup.bash"
fi
export RFID_ROOT="$_rfid_root"
[ "$_rfid_nounset" = 1 ] && set -u
unset _rfid_root _rfid_nounset
