"""Fills README.md's placeholders from the result files (run after the rows; see README)."""

import json
import subprocess
import sys
from pathlib import Path

D = Path("reports/diagnosis-12")
rows = sys.argv[1].split(",")
finals = sys.argv[2].split(",")
py = sys.executable


def run(*a):
    return subprocess.run([py, *a], capture_output=True, text=True, check=True).stdout.strip()


def tail_table(f):
    return "\n".join(line for line in Path(f).read_text().splitlines() if line.startswith("|"))


notes = {
    "r00_full": "the paper's model (causal LSTM head), today's default",
    "r01_bidir": "`model.head.bidirectional=true`",
    "r02_prior_gyroflow": "`model.prior=gyroflow`: residual on the whole-clip Gyroflow path",
    "r03_real_path": "`model.inputs.real_path=true`",
    "r04_lookahead3": "`model.head.lookahead=3` (delay mode)",
    "r04b_lookahead3_stack": "`model.head.lookahead=3 model.head.lookahead_mode=stack`",
    "r06_window64": "`window.length=64 window.stride=32 loader.batch_size=2` (same frames per step)",
    "r07_no_image_losses": "`losses.weights.flow_consistency=0 losses.weights.reconstruction=0`",
    "r08_single_stage": "`+ablation=single_stage` (all losses, lr 1e-3, one stage)",
    "r10_prior_gyroflow_finetune": "prior=gyroflow + `training/stages=finetune` (2 changes: the prior's schedule)",
    "r11_prior_bidir_path_finetune": "prior=gyroflow + bidirectional + real_path + finetune (combination)",
    "r12_gt_jitter": "`+losses.weights.gt_jitter=1.0` (supervised GT-rate term, synthetic only)",
    "r13_prior_bidir_gt_jitter": "prior=gyroflow + bidirectional + `+losses.weights.gt_jitter=10.0` (combination)",
    "r14_prior_bidir_gt_jitter_finetune": "r13 + `training/stages=finetune` (lr 1e-4, combination)",
}
table = run(str(D / "table.py"), *rows)
lines = table.splitlines()
lines[0] += " change |"
lines[1] += "---|"
for i, r in enumerate(rows):
    lines[2 + i] += f" {notes.get(r, '')} |"
s = (D / "README.md").read_text()
s = s.replace("__TABLE__", "\n".join(lines))
s = s.replace("__PERCLIP__", run(str(D / "perclip.py"), *rows))
s = s.replace(
    "__PROBE__",
    "Val windows (`loss_probe_val.md`):\n\n"
    + tail_table(D / "loss_probe_val.md")
    + "\n\nTrain windows (`SPLIT=train`, `loss_probe_train.md`):\n\n"
    + tail_table(D / "loss_probe_train.md"),
)
s = s.replace("__TAU__", tail_table(D / "tau_probe_val5.md"))
s = s.replace("__TAU10__", tail_table(D / "tau_probe_val5_beta0_10.md"))

sm = json.loads((D / "smoothers_val5.json").read_text())
t = ["| smoother | jitter | atten dB | dev deg | per clip (dB) |", "|---|---|---|---|---|"]
for n, v in sm.items():
    m = v["mean"]
    per = " / ".join(f"{c['attenuation_db']:.1f}" for c in v["clips"])
    t.append(f"| {n} | {m['jitter_deg_s']:.2f} | {m['attenuation_db']:.2f} | {m['deviation_deg']:.2f} | {per} |")
s = s.replace("__SMOOTHERS__", "\n".join(t) + "\n\n(per clip: architecture / sky / open_space / pan / roll)")
s = s.replace("__FINAL__", run(str(D / "final_table.py"), *finals))
s = s.replace("__ANALYSIS__", (D / "analysis.md").read_text().strip())
(D / "README.md").write_text(s)
