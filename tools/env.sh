# Source this file (bash) for a shell where every node, tool and colcon of the workspace works:
#     source tools/env.sh
# It activates .venv (ROS 2 Jazzy from wheels), overlays install/ (the colcon build), and keeps DDS
# on this machine: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID, unless already set.
# Run tools/bootstrap.sh first on a fresh clone (./run.sh and ./run_tests.sh do it for you).
_stewart_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ ! -x "$_stewart_root/.venv/bin/python" ]; then
    echo "stewart: no .venv yet; run $_stewart_root/tools/bootstrap.sh" >&2
    return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
source "$_stewart_root/.venv/bin/activate"
case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *)
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
case ":${CMAKE_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *)
    export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
if [ -f "$_stewart_root/install/setup.bash" ]; then
    # colcon's setup scripts read unset variables: relax `set -u` while sourcing them.
    _stewart_nounset=$([[ $- == *u* ]] && echo 1 || true); set +u
    # shellcheck disable=SC1091
    source "$_stewart_root/install/setup.bash"
    [ -n "$_stewart_nounset" ] && set -u; unset _stewart_nounset
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
# Fast DDS discovery timing for processes started together (src/stewart_ros/stewart_ros/
# fastdds_discovery.xml says why); a profile file you chose yourself wins.
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE+x}${FASTDDS_DEFAULT_PROFILES_FILE+x}" ]; then
    export FASTRTPS_DEFAULT_PROFILES_FILE=$_stewart_root/src/stewart_ros/stewart_ros/fastdds_discovery.xml
fi
# Interactive default domain for nodes started by hand. `stewart-sim run` honours a
# ROS_DOMAIN_ID you exported yourself, but not this default (it takes a free domain instead, so
# two runs never share one): STEWART_ENV_DOMAIN_ID marks the value set here.
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    export ROS_DOMAIN_ID=73 STEWART_ENV_DOMAIN_ID=73
fi
export STEWART_ROOT=$_stewart_root
unset _stewart_root
