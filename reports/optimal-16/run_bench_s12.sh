#!/bin/bash
# Session 12: the new optimal defaults scored once on the synthetic test split (data/synth-bench, 5 clips) and the
# footage test clips (data/synth-footage, 2), against gyroflow_default at its own zoom and held to max_zoom 1.1 (the
# zoom limit's 30 re-plans, the default); then the ground-truth bound (oracle_bound.py) on the same clips.
# The two *-z11-s12 reports were re-run in session 13 on the zoom limit's floor (commit 6825c3d); the bench ones
# with data= left out (the default, data/synth-bench, synthesized and prepared when absent).
set -x
export OMP_NUM_THREADS=1
PY="${PY:-python}"
for d in bench footage; do
  if [ $d = bench ]; then data=null; fr=""; else data=data/synth-footage; fr="figures.frames=[30,60,90]"; fi
  $PY -m fwstab.benchmark data=$data methods=[gyroflow_default,optimal] models=[] tensorboard=false $fr \
    work_dir=outputs/optimal-16/$d-s12 report_dir=reports/optimal-16/$d-s12
  $PY -m fwstab.benchmark data=$data methods=[gyroflow_default,optimal] models=[] tensorboard=false $fr \
    'stabilize_overrides=["warp.zoom.max_zoom=1.1"]' work_dir=outputs/optimal-16/$d-z11-s12 \
    report_dir=reports/optimal-16/$d-z11-s12
done
PYTHONPATH=src $PY reports/optimal-16/oracle_bound.py data/synth-bench/clips/test-* data/synth-footage/clips/test-* \
  2>/dev/null > reports/optimal-16/oracle_test_s12.txt
