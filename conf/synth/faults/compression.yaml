# Heavy compression: H.264 at a high CRF (blocking, smeared texture).
family: compression
compression:
  crf: 40
