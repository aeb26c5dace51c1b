# fwstab benchmark repair 'data=[data/synth-faults-saturation, data/synth-faults-dropouts]' [out=table.md]
#   The gyro repair against the ground truth of faulted synthetic clips (the IMU on the video clock by the true time
#   map): per family the real path's rate error, the repaired spans' orientation error and gyroflow_default's
#   attenuation for the raw gyro, the repaired one and the flow-only path (docs/research/gyro-repair.md).
defaults:
  - hydra: default
  - _self_

hydra:
  job:
    name: benchmark_repair

data: []                  # dataset roots (fwstab synthesize plan=benchmark synth/faults=<family> out=...)
width: 320                # px, the flow's working width for the repair
detail_width: 0           # px, the working width of the pairs over gaps and bursts (0: at width too)
spanning: true            # one flow across each gap, from the frame before it to the frame after it
anchored: true            # the flow from each piece's anchor frames to every frame inside a gap or burst too
span_frames: 10           # frames per piece of a spanning / anchored flow (the flow's reach)
anchor_max_deg: null      # deg, an anchored flow only where the view turns at most this much (null: any)
anchor_sigma_scale: 1.0   # the anchored flows' (not the pieces') sigma times this
span_width: 0             # px, the working width of the spanning / anchored flows (0: at width too)
gap_prior_scale: null     # the prior's sigma_d times this over a gap (null: RepairConfig's)
wingbeat: null            # false: no wing-beat prior mean in a vibration burst (null: RepairConfig's, on)
wingbeat_prior_scale: null  # that prior's sigma: the beat fit's residual's times this (null: RepairConfig's)
wingbeat_gaps: null       # false: no wing-beat prior mean over a gap's inserted rows (null: RepairConfig's, on)
wingbeat_gap_prior_scale: null  # that prior's sigma there: the fit's residual's times this
wingbeat_gap_context_s: null    # s of clean gyro each side of a gap for its beat (null: RepairConfig's)
wingbeat_gap_harmonics: null    # the gap's beat's harmonics (null: RepairConfig's)
wingbeat_saturation: null       # false: no wing-beat prior mean over clipped samples (null: RepairConfig's, on)
wingbeat_clip_prior_scale: null # that prior's sigma there: the fit's residual's times this
wingbeat_gap_min_sigma_deg: null  # deg, the beat only over gaps whose best spanning flow's sigma exceeds this
scale_vision: null        # false: the flow's sigmas as pair_sigma gives them (null: RepairConfig's, scaled)
vision_scale_trim: null   # the share of the largest calibration residuals that scale leaves out (null: RepairConfig's)
vision_scale_power: null  # the sigmas times the scale to this power (null: RepairConfig's)
gap_beat_cv: null         # false: the gap beat's prior scale as configured, not chosen on held-out gyro (null: on)
gap_beat_cv_scales: null  # the scales that choice tries (null: RepairConfig's)
gap_beat_cv_sep_s: null   # s between a gap and each held-out stretch (null: RepairConfig's)
gap_beat_cv_departure: null  # a gap's flow this many times rougher than the stretches': the configured scale
burst_join_s: null        # s, detected bursts closer than this are one (null: RepairConfig's)
bias: false               # true: the gyro-vs-video offset taken as the gyro's bias and removed from the log
misalignment: false       # true: the gyro-vs-video 3x3 taken as the gyro's
always: false             # repair fault-free logs too (with bias / misalignment)
out: null                 # the table (Markdown) written here too
