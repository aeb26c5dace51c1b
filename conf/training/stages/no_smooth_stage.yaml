# A diagnostic schedule: the paper's schedule without the smoothness-only first stage (its 200 iterations go to
# the bounded stage), for a model that starts at a classical prior (smoothness alone pulls it off the prior).
- {name: bounded, steps: 500, lr: 5.0e-4, grad_clip: 1.0, losses: [smoothness, distortion, protrusion]}
- {name: full, steps: 500, lr: 1.0e-4, grad_clip: 1.0, losses: [smoothness, distortion, protrusion, flow_consistency, reconstruction]}
