#!/usr/bin/env bash
# Session c rows (issue #12): the shipped recipe (make train-full's data: 32 clips, steps_scale 0.3) + one change,
# trained in the worktree $WT (default /work/wt-c; session 9: WT=/work/wt-s9 via s9/run.sh), then score.py on
# data/synth-v20 and gen/synth-vt when present (validation only).
set -u
WT=${WT:-/work/wt-c}
cd "$WT"
mkdir -p logs
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=$WT/src
PY=/work/main/.venv/bin/python
D32="default_data.out=data/synth-train32 default_data.name=synth-train32 default_data.splits={train:32,val:2,test:0}"
name=$1; shift
d=outputs/train/$name
if [ ! -f "$d/checkpoints/last.ckpt" ]; then
  start=$(date +%s)
  $PY -m fwstab.train steps_scale=0.3 final_eval=false test_after_fit=false clip_scores=false $D32 "$@" +out_dir=$d > logs/$name.log 2>&1
  echo "$name train_s $(( $(date +%s) - start ))" >> logs/queue_c.log
fi
for data in data/synth-v20 gen/synth-vt; do
  [ -d $data ] || continue
  tag=$(basename $data)
  [ -f "$d/score_$tag.json" ] || $PY reports/diagnosis-12/score.py --data $data --ckpt $name=$d/checkpoints/last.ckpt \
     --json $d/score_$tag.json >> logs/queue_c.log 2>&1
done
