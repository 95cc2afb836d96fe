#!/usr/bin/env bash
# Set up everything the workspace needs, inside the repository only, and skip what is current:
#   1. .venv/ (CPython 3.11) with uv, then the exact wheel set of requirements.lock;
#   2. the repair of the ROS message wheels' exported CMake targets (build-machine paths);
#   3. colcon build of src/ into build/ install/ log/.
# Each step leaves a stamp; a second run with nothing changed only compares stamps (~1 s).
# Usage: tools/bootstrap.sh [--venv-only] [--force]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
venv="$root/.venv"
uv_version=0.13.15
venv_only=0; force=0
for arg in "$@"; do
    case "$arg" in
        --venv-only) venv_only=1 ;;
        --force) force=1 ;;
        *) echo "bootstrap: unknown option '$arg' (valid: --venv-only --force)" >&2; exit 2 ;;
    esac
done
say() { printf '[bootstrap] %s\n' "$*"; }
# Write the .pyc files of a tree now. Where PYTHONDONTWRITEBYTECODE is set (as on this machine
# and its CI), Python never writes them itself, and uv and colcon install without them: every
# process then compiled every module it imported from source, each time (numpy, scipy, rclpy,
# numba: 2-3 s of a node's start-up and of the orchestrator's parameter check). Reading .pyc
# files is not affected by that variable. Only a matter of speed: a file that does not compile
# (a wheel's template or test data) is named, not fatal.
compile_bytecode() {
    local t=$EPOCHREALTIME
    mkdir -p "$root/log"
    if ! "$venv/bin/python" -m compileall -q -j 0 "$1" >"$root/log/bootstrap-compileall.txt" 2>&1; then
        say "some files of $1 did not compile to bytecode (log/bootstrap-compileall.txt); they are compiled when imported"
    fi
    say "bytecode of $1 written in $(awk -v a="$t" -v b="$EPOCHREALTIME" 'BEGIN{printf "%.1f", b-a}') s"
}
t0=$EPOCHREALTIME

# --- 1. virtual environment -------------------------------------------------------------
python=${STEWART_PYTHON:-}
if [ -z "$python" ]; then
    for candidate in python3.11 python3; do
        if command -v "$candidate" >/dev/null 2>&1 &&
           "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
            python=$(command -v "$candidate"); break
        fi
    done
fi
# A venv whose creation was cut short (no activate script yet) is made again.
if [ ! -x "$venv/bin/python" ] || [ ! -f "$venv/bin/activate" ] \
        || ! "$venv/bin/python" -c 'import sys' >/dev/null 2>&1; then
    [ -n "$python" ] || { echo "bootstrap: CPython 3.11 not found (the ROS 2 Jazzy wheels are cp311 here); set STEWART_PYTHON" >&2; exit 1; }
    say "creating .venv with $python"
    rm -rf "$venv"
    "$python" -m venv "$venv"
fi
if [ "$("$venv/bin/uv" --version 2>/dev/null | cut -d' ' -f2)" != "$uv_version" ]; then
    say "installing uv $uv_version into .venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "uv==$uv_version"
fi
[ "$venv_only" = 1 ] && exit 0

lock_hash=$(sha256sum requirements.lock | cut -d' ' -f1)
if [ "$force" = 1 ] || [ "$(cat "$venv/.stewart-lock" 2>/dev/null)" != "$lock_hash" ]; then
    say "installing the locked wheel set (ROS 2 Jazzy, numerics, colcon; $(grep -c '==' requirements.lock) pins)"
    # Install into a clean site-packages: syncing one ROS wheel set over another can drop modules
    # that two wheels ship (seen with rosidl_adapter), so a changed lock means a fresh venv.
    if [ -f "$venv/.stewart-lock" ]; then
        say "lock changed: recreating .venv"
        rm -rf "$venv" && "${python:-python3.11}" -m venv "$venv"
        "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "uv==$uv_version"
    fi
    VIRTUAL_ENV="$venv" "$venv/bin/uv" pip sync --require-hashes --python "$venv/bin/python" requirements.lock
    "$venv/bin/python" -c 'import rclpy, rosidl_adapter, rosidl_generator_py, catkin_pkg, em, numpy, scipy, rosbags, mcap' \
        || { echo "bootstrap: the installed wheel set is incomplete (see above)" >&2; exit 1; }
    # 2. The message wheels' CMake exports name the wheel builder's interpreter paths; point them at
    #    this interpreter's include dir and numpy's, inside .venv only (idempotent: re-run after sync).
    py_inc=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
    np_inc=$("$venv/bin/python" -c 'import numpy; print(numpy.get_include())')
    n=0
    for f in "$venv"/share/*/cmake/export_*__rosidl_generator_pyExport.cmake; do
        if grep -q '/opt/python/cp311-cp311' "$f"; then
            sed -i -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g" \
                   -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g" "$f"
            n=$((n + 1))
        fi
    done
    if grep -lq '/opt/python/cp311-cp311' "$venv"/share/*/cmake/export_*__rosidl_generator_pyExport.cmake 2>/dev/null; then
        echo "bootstrap: unrepaired build-machine path left in the CMake exports:" >&2
        grep -l '/opt/python/cp311-cp311' "$venv"/share/*/cmake/export_*__rosidl_generator_pyExport.cmake >&2
        exit 1
    fi
    say "repaired build-machine paths in $n CMake export files"
    echo "$lock_hash" > "$venv/.stewart-lock"
    force=1  # a new wheel set invalidates the build
fi

# --- 3. colcon build --------------------------------------------------------------------
src_hash=$( { find src -type f -not -path '*/__pycache__/*' -printf '%P %s %T@\n' | sort; cat colcon.meta; echo "$lock_hash"; } | sha256sum | cut -d' ' -f1)
if [ "$force" = 1 ] || [ ! -f install/setup.bash ] || [ "$(cat install/.stewart-src 2>/dev/null)" != "$src_hash" ]; then
    say "colcon build (src/ changed)"
    (
        export PATH="$venv/bin:$PATH" VIRTUAL_ENV="$venv"
        export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
        export CMAKE_PREFIX_PATH="$venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
        export PYTHONNOUSERSITE=1
        mkdir -p log
        # Progress lines on the terminal, everything in log/bootstrap-colcon.txt; the tail of it
        # is shown if the build fails.
        if ! "$venv/bin/colcon" --log-base log build --base-paths src --build-base build \
                --install-base install --metas colcon.meta \
                --event-handlers console_direct- console_cohesion+ status- summary+ console_start_end+ \
                > log/bootstrap-colcon.txt 2>&1; then
            tail -n 40 log/bootstrap-colcon.txt >&2
            echo "bootstrap: colcon build failed (full output: log/bootstrap-colcon.txt)" >&2
            exit 1
        fi
        grep -E '^(Finished|Summary)' log/bootstrap-colcon.txt | sed 's/^/[bootstrap]   /'
    )
    # numba's machine-code cache lives next to the installed sources; an index written by an
    # older build can name types that no longer exist, so start it afresh and fill it now, so
    # that no node (or test) pays the compile time.
    find install -path '*/__pycache__/*' \( -name '*.nbi' -o -name '*.nbc' \) -delete
    # shellcheck disable=SC1091
    secs=$(bash -c 'source tools/env.sh && python -c "from stewart_model import kernels; print(f\"{kernels.warm_up():.1f}\")"') \
        || { echo "bootstrap: compiling the plant step (numba) failed" >&2; exit 1; }
    say "compiled the plant step (numba) in $secs s"
    # The simulator's drive step (stewart_sim.plant.drive_kernel: it inlines the plant step).
    secs=$(bash -c 'source tools/env.sh && python -c "import time; t = time.perf_counter(); from stewart_sim.plant import drive_kernel as d; d.warm_up(); print(f\"{time.perf_counter() - t:.1f}\")"') \
        || { echo "bootstrap: compiling the drive step (numba) failed" >&2; exit 1; }
    say "compiled the drive step (numba) in $secs s"
    # The controller step: its explicit signatures compile at import (timed here with it).
    secs=$(bash -c 'source tools/env.sh && python -c "import time; t = time.perf_counter(); from stewart_control import _compiled_step as s; s.warm_up(); print(f\"{time.perf_counter() - t:.1f}\")"') \
        || { echo "bootstrap: compiling the controller step (numba) failed" >&2; exit 1; }
    say "compiled the controller step (numba) in $secs s"
    # The lockstep nodes' compiled hops (their runs call the drive and the law compiled above).
    secs=$(bash -c 'source tools/env.sh && python -c "import time; t = time.perf_counter(); from stewart_sim.plant.node import load_hops as p; from stewart_control.controller_node import load_hops as c; p(); c(); print(f\"{time.perf_counter() - t:.1f}\")"') \
        || { echo "bootstrap: compiling the lockstep hops (numba) failed" >&2; exit 1; }
    say "compiled the lockstep hops (numba) in $secs s"
    compile_bytecode install
    echo "$src_hash" > install/.stewart-src
fi
# --- 4. bytecode of the wheels ------------------------------------------------------------
# Once per wheel set: see compile_bytecode (without it a node spent seconds compiling scipy).
if [ "$(cat "$venv/.stewart-pyc" 2>/dev/null)" != "$lock_hash" ]; then
    compile_bytecode "$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
    echo "$lock_hash" > "$venv/.stewart-pyc"
fi
say "ready in $(awk -v a="$t0" -v b="$EPOCHREALTIME" 'BEGIN{printf "%.1f", b-a}') s"
