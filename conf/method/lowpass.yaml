# Zero-phase Butterworth low-pass of the path's rotation (fwstab/smoothing/lowpass.py): the real path's offsets
# from a smooth reference, filtered forward and backward in the tangent space at each output frame. A sharper
# band split than plain3d: the wing beat (3-12 Hz) is removed, maneuvers below the cutoff pass.
_target_: fwstab.smoothing.lowpass.LowPass
cutoff_hz: 0.75           # Hz; chosen on 20 validation flights (docs/research/prior-and-bank.md); auto: per flight,
                          # 0.4 Hz for shake about a steady heading, else 0.75 (docs/research/auto-cutoff.md)
order: 2                  # Butterworth order of each pass (1..8); the pair's response is 1 / (1 + (f / fc)^(4 order))
