#!/usr/bin/env bash
# Session 9 rows (issue #12): the shipped recipe (make train-full's data: 32 clips, steps_scale 0.3) + one change,
# trained in /work/wt-s9, then score.py on data/synth-v20 (validation only).
set -u
cd /work/wt-s9
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt-s9/src
PY=/work/main/.venv/bin/python
D32="default_data.out=data/synth-train32 default_data.name=synth-train32 default_data.splits={train:32,val:2,test:0}"
name=$1; shift
d=outputs/train/$name
if [ ! -f "$d/checkpoints/last.ckpt" ]; then
  start=$(date +%s)
  $PY -m fwstab.train steps_scale=0.3 final_eval=false test_after_fit=false clip_scores=false $D32 "$@" +out_dir=$d > logs/$name.log 2>&1
  echo "$name train_s $(( $(date +%s) - start ))" >> logs/queue.log
fi
[ -f "$d/score_v20.json" ] || $PY reports/diagnosis-12/score.py --data data/synth-v20 --ckpt $name=$d/checkpoints/last.ckpt \
   --json $d/score_v20.json >> logs/queue.log 2>&1
