#!/usr/bin/env bash
# Session c queue, one job at a time: wait for c01, make gen/synth-vt, references, then the other rows.
set -u
cd /work/wt-c
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt-c/src
PY=/work/main/.venv/bin/python
while pgrep -f "run_c.sh c01_win64" > /dev/null; do sleep 10; done
echo "vt start $(date +%T)" >> logs/queue_c.log
[ -d gen/synth-vt ] || $PY reports/diagnosis-12/make_valt.py 10 300 gen/synth-vt > logs/make_vt.log 2>&1
echo "vt done $(date +%T)" >> logs/queue_c.log
for data in data/synth-v20 gen/synth-vt; do
  tag=$(basename $data)
  [ -f outputs/score_${tag}_ref.json ] || $PY reports/diagnosis-12/score.py --data $data --method none \
     --method gyroflow_default --method plain3d --ckpt shipped=src/fwstab/weights/full.ckpt \
     --json outputs/score_${tag}_ref.json >> logs/queue_c.log 2>&1
done
echo "refs done $(date +%T)" >> logs/queue_c.log
reports/diagnosis-12/run_c.sh c01_win64 window.length=64
reports/diagnosis-12/run_c.sh c02_bank_per_axis model.bank_per_axis=true
echo "c02 done $(date +%T)" >> logs/queue_c.log
reports/diagnosis-12/run_c.sh c03_win96 window.length=96
echo "c03 done $(date +%T)" >> logs/queue_c.log
reports/diagnosis-12/run_c.sh c00_baseline
echo "c00 done $(date +%T)" >> logs/queue_c.log
