# Haze: contrast loss toward a veil colour.
family: haze
haze:
  amount: 0.6
  colour_bgr: [205.0, 200.0, 195.0]
