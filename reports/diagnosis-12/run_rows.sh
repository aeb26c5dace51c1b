#!/usr/bin/env bash
# Runs the diagnosis rows one after another: each line of the rows file is "name|overrides".
# Every row: python -m fwstab.train steps_scale=0.3 final_eval=false test_after_fit=false <overrides>
# then the clip-level scorer on the val clips. Logs in logs/<name>.log, run folders in outputs/train/<name>.
set -u
cd /work/wt-exp12
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt-exp12/src
PY=/work/main/.venv/bin/python
while IFS='|' read -r name ov; do
  [ -z "$name" ] && continue
  case "$name" in \#*) continue;; esac
  [ -f "outputs/train/$name/metrics.yaml" ] && continue
  echo "=== $name: $ov" >> logs/queue.log
  start=$(date +%s)
  nice -n 5 $PY -m fwstab.train steps_scale=0.3 final_eval=false test_after_fit=false $ov +out_dir=outputs/train/$name > logs/$name.log 2>&1
  end=$(date +%s)
  echo "$name train_s $((end-start))" >> logs/queue.log
  echo "$((end-start))" > outputs/train/$name/wall_s.txt
  nice -n 5 $PY reports/diagnosis-12/score.py --ckpt $name=outputs/train/$name/checkpoints/last.ckpt \
     --json outputs/train/$name/clip_val.json >> logs/queue.log 2>&1
done < "${1:-reports/diagnosis-12/rows.txt}"
