#!/bin/bash
# The zoom-limit runs of reports/optimal-16/README.md ("held to the budget"): gyroflow_default and plain3d at
# warp.zoom.max_zoom=1.1 with the zoom limit's re-plans (fwstab.stabilize.zoom_limit), 5 (the default,
# Gyroflow's) and 30; the synthetic test split and the footage test clips. OMP_NUM_THREADS=1.
set -x
export OMP_NUM_THREADS=1
PY="${PY:-python}"
for it in 5 30; do
  $PY -m fwstab.benchmark methods=[gyroflow_default,plain3d] models=[] tensorboard=false \
    "stabilize_overrides=[\"warp.zoom.max_zoom=1.1\",\"warp.zoom.limit_iterations=$it\"]" \
    work_dir=outputs/optimal-16/bench-z11-limit$it report_dir=reports/optimal-16/bench-z11-limit$it
  $PY -m fwstab.benchmark data=data/synth-footage methods=[gyroflow_default,plain3d] models=[] tensorboard=false \
    "stabilize_overrides=[\"warp.zoom.max_zoom=1.1\",\"warp.zoom.limit_iterations=$it\"]" \
    work_dir=outputs/optimal-16/footage-z11-limit$it report_dir=reports/optimal-16/footage-z11-limit$it \
    figures.frames=[30,60,90]
done
