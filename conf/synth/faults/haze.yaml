# Haze: contrast loss toward a veil colour. Measured on the benchmark's 5 test clips: contrast 0.40x, brightness
# 1.23-1.39x the clean frames'.
family: haze
haze:
  amount: 0.6
  colour_bgr: [205.0, 200.0, 195.0]
