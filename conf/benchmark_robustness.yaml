# fwstab benchmark robustness   (every fault family against the methods, path-level ground truth, no video)
#   'families=[none,dropouts,clock]' clips_per_family=2        a part of the grid
#   'sets=[synth,footage]' footage_video=../shared/data/real/gopro-karma/karma.mp4   the footage set too
# Each family's faulted split is synthesized once under data/ when missing; the report goes to report_dir.
defaults:
  - hydra: default
  - warp/zoom: adaptive
  - _self_

hydra:
  job:
    name: benchmark_robustness

families: [none, saturation, dropouts, clock, bias_walk, vibration, misalignment, jitter, mixed,
           low_light, haze, compression, blur]
clean: none                  # the family every other is compared with (table b)
sets: [synth]                # which of datasets to run
footage_video: ../shared/data/real/gopro-karma/karma.mp4   # the footage set's source video
datasets:                    # per set: the split's folder and name ({family} filled in), the synthesize overrides
  synth:                     # the clean benchmark test split's clips (conf/plan/benchmark.yaml), faulted
    root: data/synth-faults-{family}
    name: synth-faults-{family}
    overrides: [plan=benchmark]
    families: null           # null: all of families
  footage:                   # the footage benchmark's recipe (make report-footage), faulted
    root: data/synth-footage-faults-{family}
    name: synth-footage-faults-{family}
    overrides: [seed=200, synth/scene=footage, "synth.scene.path=${footage_video}", synth/video=medium,
                synth.video.duration_s=4.0, "splits={train: 0, val: 0, test: 2}", "categories=[open_space, pan]"]
    families: [none, saturation, dropouts, clock, mixed]
split: test
clips_per_family: null       # the first n clips of each split (null: all)

rows:                        # name -> {method: <path spec> | checkpoint: <ckpt>, repair: auto|off, prior: bool}
  none: {method: none}
  gyroflow_default (repair off): {method: gyroflow_default, repair: "off"}   # the gyro trusted
  gyroflow_default: {method: gyroflow_default}
  lowpass: {method: lowpass}
  flow_only: {method: flow_only}
  model: {checkpoint: src/fwstab/weights/full.ckpt}
  model prior: {checkpoint: src/fwstab/weights/full.ckpt, prior: true}   # the network zeroed
truth_rows: [gyroflow_default]          # also planned on the true IMU clock ("<row> @ sync=truth")
comparisons: [[model, model prior], [model, gyroflow_default]]          # tables (c), (d): a minus b
sync_rows: [gyroflow_default (repair off), gyroflow_default, model]      # table (e): their sync error, spans
target_loss_db: 1.0          # table (b): the best row loses at most this against clean
oracles: [model prior]       # table (f): the ground-truth bound on these rows' real camera inside their crop
oracle_iterations: 8         # its re-linearisations of the crop constraints

horizon_lock: 0.0            # as fwstab stabilize
pitch_lock: 0.0
allow_partial: false
warp:
  rows: 17
  lens_correction: 1.0

resume: true                 # reuse work_dir/<set>-<family>.json when rows, options and clips match
work_dir: outputs/robustness # kept results, the clips' links, the model's temporary preparations
report_dir: reports/robustness
regenerate: null             # the command the README names to rebuild it (null: the one that ran)
