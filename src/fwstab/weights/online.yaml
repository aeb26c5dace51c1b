file: online.ckpt
source: outputs/train-online/checkpoints/last.ckpt
command: make train-online
commit: 0d495cd
torch_threads: 1
run:
  data: null
  default_data:
    out: data/synth-train32
    name: synth-train32
    seed: 0
    splits:
      train: 32
      val: 2
      test: 0
    categories:
    - architecture
    - sky
    - open_space
    - pan
    - roll
    imu_orientation: XYZ
    workers: 1
  seed: 0
  steps_scale: 0.3
  ablation: online
