# A diagnostic schedule: one stage, all losses, a low learning rate (1e-4) for 1000 iterations: fine-tuning a
# residual on a classical prior without the high-lr stages.
- {name: finetune, steps: 1000, lr: 1.0e-4, grad_clip: 1.0, losses: [smoothness, distortion, protrusion, flow_consistency, reconstruction]}
