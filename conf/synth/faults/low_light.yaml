# Low light: lower exposure gain and strong sensor noise (read noise + shot noise). Measured on the benchmark's
# 5 test clips: brightness 0.29x, contrast 0.32x the clean frames', 7.7-9.2 dB PSNR against them.
family: low_light
low_light:
  gain: 0.3
  read_noise: 5.0          # grey levels, 1 sigma (on top of synth.video.pixel_noise)
  shot_noise: 1.0          # noise variance per grey level of signal
