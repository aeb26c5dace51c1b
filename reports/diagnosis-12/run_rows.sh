#!/usr/bin/env bash
# Runs the diagnosis rows one after another: each line of the rows file is "name|overrides".
# Every row: python -m fwstab.train steps_scale=0.3 final_eval=false test_after_fit=false <overrides>
# (STEPS=... overrides the scale), then the clip-level scorer on the val clips of data/synth-train and, when
# data/synth-v5 is prepared, on its 5 val clips. Logs in logs/<name>.log, run folders in outputs/train/<name>.
# Rows already trained / scored are skipped, so the runner can be restarted. WAIT_PID: wait for that process.
set -u
ROOT=${ROOT:-/work/main}; cd "$ROOT"
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=$ROOT/src
PY=${PY:-/work/main/.venv/bin/python}
if [ -n "${WAIT_PID:-}" ]; then while kill -0 "$WAIT_PID" 2>/dev/null; do sleep 5; done; fi
mapfile -t LINES < "${1:-reports/diagnosis-12/rows.txt}"
for line in "${LINES[@]}"; do
  name=${line%%|*}; ov=${line#*|}
  [ -z "$name" ] && continue
  case "$name" in \#*) continue;; esac
  d=outputs/train/$name
  if [ ! -f "$d/metrics.yaml" ]; then
    echo "=== $name: $ov" >> logs/queue.log
    start=$(date +%s)
    nice -n 5 $PY -m fwstab.train steps_scale=${STEPS:-0.3} final_eval=false test_after_fit=false $ov +out_dir=$d > logs/$name.log 2>&1
    end=$(date +%s)
    echo "$name train_s $((end-start))" >> logs/queue.log
    echo "$((end-start))" > $d/wall_s.txt
  fi
  [ -f "$d/checkpoints/last.ckpt" ] || continue
  [ -f "$d/clip_val.json" ] || nice -n 5 $PY reports/diagnosis-12/score.py --ckpt $name=$d/checkpoints/last.ckpt \
     --json $d/clip_val.json >> logs/queue.log 2>&1
  if [ -f data/synth-v5/.val5-ready ] && [ ! -f "$d/clip_val5.json" ]; then
    nice -n 5 $PY reports/diagnosis-12/score.py --data data/synth-v5 --ckpt $name=$d/checkpoints/last.ckpt \
       --json $d/clip_val5.json >> logs/queue.log 2>&1
  fi
done
