#!/bin/bash
# The measured runs of reports/optimal-16/README.md (one after the other; OMP_NUM_THREADS=1).
set -x
export OMP_NUM_THREADS=1
PY="${PY:-python}"
$PY -m fwstab.benchmark methods=[gyroflow_default,optimal] models=[] tensorboard=false \
  work_dir=outputs/optimal-16/bench report_dir=reports/optimal-16/bench
$PY -m fwstab.benchmark methods=[gyroflow_default,optimal] models=[] tensorboard=false \
  'stabilize_overrides=["warp.zoom.max_zoom=1.1"]' work_dir=outputs/optimal-16/bench-z11 report_dir=reports/optimal-16/bench-z11
$PY -m fwstab.benchmark data=data/synth-footage methods=[gyroflow_default,optimal] models=[] tensorboard=false \
  work_dir=outputs/optimal-16/footage report_dir=reports/optimal-16/footage figures.frames=[30,60,90]
$PY -m fwstab.benchmark data=data/synth-footage methods=[gyroflow_default,optimal] models=[] tensorboard=false \
  'stabilize_overrides=["warp.zoom.max_zoom=1.1"]' work_dir=outputs/optimal-16/footage-z11 \
  report_dir=reports/optimal-16/footage-z11 figures.frames=[30,60,90]
