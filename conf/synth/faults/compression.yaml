# Heavy compression: H.264 at a high CRF (blocking, smeared texture). Measured on the benchmark's 5 test clips
# (640x360): 8-10 % of the CRF-18 file size, 23.6-27.7 dB PSNR against the clean video.
family: compression
compression:
  crf: 40
