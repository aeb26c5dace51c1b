# Low light: lower exposure gain and strong sensor noise (read noise + shot noise).
family: low_light
low_light:
  gain: 0.3
  read_noise: 5.0          # grey levels, 1 sigma (on top of synth.video.pixel_noise)
  shot_noise: 1.0          # noise variance per grey level of signal
