#!/usr/bin/env bash
# Session 12: method=optimal's target and cost, chosen on validation flights only (path level, quick_eval.py;
# data/synth-v20 = reports/diagnosis-12/s10/make_v20.py, data/synth-footage-val = the footage generator, seed 201).
# Every row at max_zoom 1.1 (the method's and the zoom's), the zoom limit's re-plans as in stabilize.
set -u
PY=${PY:-.venv/bin/python}
export PYTHONPATH=src
Z="warp.zoom.max_zoom=1.1"
rows=(
  "method=optimal"
  "method=optimal method.relative=true method.velocity=1 method.acceleration=0 method.jerk=0 method.follow=0"
  "method=optimal method.relative=true method.velocity=1 method.acceleration=0 method.jerk=0 method.follow=0 method.follow_path=lowpass"
  "method=optimal method.relative=true method.velocity=1 method.acceleration=0 method.jerk=0 method.follow=0.01 method.follow_path=lowpass"
  "method=gyroflow_default"
  "method=lowpass"
)
for set in data/synth-v20 data/synth-footage-val; do
  for r in "${rows[@]}"; do
    echo "## $set :: $r"
    $PY reports/optimal-16/quick_eval.py $set/clips/val-* -- $r $Z 2>/dev/null
  done
  echo "## $set :: method=gyroflow_default (unlimited zoom)"
  $PY reports/optimal-16/quick_eval.py $set/clips/val-* -- method=gyroflow_default 2>/dev/null
done
# later rounds: the lowpass target, velocity 1, with one more term (`round <key> <values...>`)
round() {
  local key=$1; shift
  local base="method=optimal method.relative=true method.velocity=1 method.acceleration=0 method.jerk=0 method.follow=0 method.follow_path=lowpass"
  for set in data/synth-v20 data/synth-footage-val; do
    for x in "$@"; do
      r="${base/method.$key=0 /method.$key=$x }"
      echo "## $set :: $r"
      $PY reports/optimal-16/quick_eval.py $set/clips/val-* -- $r $Z 2>/dev/null
    done
  done
}
round follow 0.001 0.003  # second round (after the first's rows)
# third round: a little acceleration with the velocity term (re-run on regenerated data at the start of session 13:
# v20 on the session-12 code, footage-val with the zoom limit's floor so that optimal is not re-planned, as above)
round acceleration 0.1 1
