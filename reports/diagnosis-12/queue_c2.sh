#!/usr/bin/env bash
# After queue_c.sh: the baseline again with another seed (run-to-run spread of the recipe).
set -u
cd /work/wt-c
while pgrep -f "queue_c.sh" > /dev/null; do sleep 10; done
reports/diagnosis-12/run_c.sh c04_baseline_seed1 seed=1
echo "c04 done $(date +%T)" >> logs/queue_c.log
