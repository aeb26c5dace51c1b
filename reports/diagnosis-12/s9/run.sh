#!/usr/bin/env bash
# Session 9 rows (issue #12): the shipped recipe + one change (../run_c.sh), trained in the worktree /work/wt-s9;
# the score lands in /work/wt-s9/outputs/train/<row>/score_synth-v20.json (copied to rows/<row>.json here).
# (The rows in rows/ were made by this script's first version, which scored v20 alone into score_v20.json.)
WT=/work/wt-s9 exec "$(dirname "$0")/../run_c.sh" "$@"
