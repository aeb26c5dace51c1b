#!/usr/bin/env bash
# Session 6 rows (issue #12): train each row (the shipped recipe: 32 clips, steps_scale 0.3, + one change) in
# the worktree, then score.py on data/synth-v20 and gen/synth-vt (ground truth, validation only).
set -u
cd /work/wt-s
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt-s/src
PY=/work/main/.venv/bin/python
mapfile -t LINES < "${1:-reports/diagnosis-12/rows_s6.txt}"
for line in "${LINES[@]}"; do
  name=${line%%|*}; ov=${line#*|}
  case "$name" in ''|\#*) continue;; esac
  d=outputs/train/$name
  if [ ! -f "$d/checkpoints/last.ckpt" ]; then
    start=$(date +%s)
    $PY -m fwstab.train steps_scale=0.3 final_eval=false test_after_fit=false $ov +out_dir=$d > logs/$name.log 2>&1
    echo "$name train_s $(( $(date +%s) - start ))" >> logs/queue_s6.log
  fi
  for data in data/synth-v20 gen/synth-vt; do
    tag=$(basename $data)
    [ -f "$d/score_$tag.json" ] || $PY reports/diagnosis-12/score.py --data $data --ckpt $name=$d/checkpoints/last.ckpt \
       --json $d/score_$tag.json >> logs/queue_s6.log 2>&1
  done
done
