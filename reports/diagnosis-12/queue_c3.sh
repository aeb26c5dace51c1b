#!/usr/bin/env bash
# After queue_c2.sh: the per-axis row again with seed 1 (its spread against the baseline's).
set -u
cd /work/wt-c
while pgrep -f "queue_c2.sh" > /dev/null; do sleep 10; done
reports/diagnosis-12/run_c.sh c05_bank_per_axis_seed1 model.bank_per_axis=true seed=1
echo "c05 done $(date +%T)" >> logs/queue_c.log
