#!/usr/bin/env bash
# Run a study and then its report:  bash scripts/run_study.sh A|B [extra Hydra overrides]
#   A: free evolution vs the original body, side by side (one core each), then 100-episode
#      evaluations of each run's best genome and the report.
#   B: the four augmentations x 2 seeds as two multiruns side by side (one per seed, one core
#      each), then the report.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export SDL_VIDEODRIVER=dummy
study=${1:?usage: run_study.sh A|B [overrides]}
shift
stamp=$(date +%Y-%m-%d_%H-%M-%S)
case "$study" in
  A)
    out=outputs/study_a/$stamp
    mkdir -p "$out"
    for morphology in legs fixed; do
      "$PY" train.py experiment=study_a morphology=$morphology evaluator.num_workers=1 \
        logger.progress_bar=false hydra.run.dir="$out/$morphology" "$@" \
        > "$out/$morphology.log" 2>&1 &
    done
    wait
    for morphology in legs fixed; do
      "$PY" -m morph_rl.evaluate "$out/$morphology" --episodes 100 --genome best_eval
    done
    ;;
  B)
    out=outputs/multirun/study_b/$stamp
    mkdir -p "$out"
    for seed in 0 1; do
      "$PY" train.py -m experiment=study_b seed=$seed evaluator=serial logger.progress_bar=false \
        hydra.sweep.dir="$out/seed$seed" "$@" > "$out/seed$seed.log" 2>&1 &
    done
    wait
    ;;
  *) echo "unknown study '$study' (A or B)" >&2; exit 2 ;;
esac
"$PY" -m morph_rl.report "$out" --out "$out/report"
echo "study $study: runs and report in $out"
