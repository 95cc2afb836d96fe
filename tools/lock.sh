#!/usr/bin/env bash
# Re-resolve requirements.in into requirements.lock (exact versions, hashes) for CPython 3.11 on
# manylinux x86_64, the only platform the ROS wheels exist for. Run after editing requirements.in.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/tools/bootstrap.sh" --venv-only
"$root/.venv/bin/uv" pip compile "$root/requirements.in" \
    --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
    --generate-hashes --no-header --quiet -o "$root/requirements.lock"
echo "wrote requirements.lock ($(grep -c '==' "$root/requirements.lock") pins)"
