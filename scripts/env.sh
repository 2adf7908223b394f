# Source me (bash): the project's venv plus the colcon install/ overlay.
#   source scripts/env.sh
# Afterwards `mars-lander`, `python -c "import rclpy, mars_lander_msgs"` and
# ament_index_python's lookup of mars_lander all work. Run scripts/setup.sh first.
_ml_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_ml_venv="${MARS_LANDER_VENV:-$_ml_root/.venv}"
if [ ! -x "$_ml_venv/bin/python" ] || [ ! -f "$_ml_root/install/setup.bash" ]; then
    echo "env.sh: error: environment not prepared; run: make setup" >&2
    return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
VIRTUAL_ENV_DISABLE_PROMPT=1 source "$_ml_venv/bin/activate"
case ":${AMENT_PREFIX_PATH:-}:" in *":$_ml_venv:"*) ;; *)
    export AMENT_PREFIX_PATH="$_ml_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$_ml_venv:"*) ;; *)
    export CMAKE_PREFIX_PATH="$_ml_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
# colcon's setup scripts read unset variables: relax `set -u` while sourcing them.
_ml_nounset=0; case $- in *u*) _ml_nounset=1; set +u ;; esac
# shellcheck disable=SC1091
COLCON_CURRENT_PREFIX="$_ml_root/install" source "$_ml_root/install/setup.bash"
[ "$_ml_nounset" = 1 ] && set -u
export ROS_DISTRO="${ROS_DISTRO:-jazzy}"
unset _ml_root _ml_venv _ml_nounset
