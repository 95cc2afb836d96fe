#!/usr/bin/env bash
# Re-record the reference bags of the paper scenarios into bags/ (lockstep, default parameters,
# every topic decimated to 100 Hz of sim time so each bag stays a few MB), and write the
# analysis of each as bags/<scenario>.expected_metrics.json: the documented metrics that
# test/system/test_reference_bags.py checks. Run after a deliberate change of the model.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/tools/bootstrap.sh"
# shellcheck disable=SC1091
source "$root/tools/env.sh"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for scenario in "${@:-heave_300mm roll_13deg}"; do
  for s in $scenario; do
    echo "[reference] recording $s"
    stewart-sim run "$s" --out "$work/$s" --record-rate-hz 100 --no-analysis
    rm -rf "$root/bags/$s"
    mkdir -p "$root/bags"
    cp -r "$work/$s/bag" "$root/bags/$s"
    python - "$root/bags/$s" "$root/bags/$s.expected_metrics.json" <<'PY'
import sys
from stewart_sim.analysis.load import load_run
from stewart_sim.analysis.metrics import compute_metrics, write_json
metrics = compute_metrics(load_run(sys.argv[1]))
metrics['bag'] = 'bags/' + sys.argv[1].rstrip('/').rsplit('/', 1)[-1]
write_json(metrics, sys.argv[2])
PY
    du -sh "$root/bags/$s"
  done
done
