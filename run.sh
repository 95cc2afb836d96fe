#!/usr/bin/env bash
# The main job: set up what is missing, then run a scenario (default: `stewart-sim run
# heave_300mm`, the paper's Fig. 3 case). Usage: ./run.sh [stewart-sim arguments]
set -euo pipefail
root=$(cd "$(dirname "$0")" && pwd)
"$root/tools/bootstrap.sh"
# shellcheck disable=SC1091
source "$root/tools/env.sh"
if [ $# -eq 0 ]; then set -- run heave_300mm; fi
exec stewart-sim "$@"
