#!/usr/bin/env bash
# The whole test suite: set up what is missing (venv, wheels, colcon build), then pytest.
# Usage: ./run_tests.sh [pytest arguments]
set -euo pipefail
root=$(cd "$(dirname "$0")" && pwd)
"$root/tools/bootstrap.sh"
# shellcheck disable=SC1091
source "$root/tools/env.sh"
cd "$root"
exec python -m pytest "$@"
