# OpenCV DIS at its "fast" preset (every parameter of conf/motion/flow/dis.yaml left at the preset's value):
# the network's preparation (train, prepare, benchmark). 1.4 ms per 320x180 frame pair against medium's 4.5,
# median error ~0.5 px against medium's ~0.3 (reports/speed-12). Gyro-video sync keeps medium.
_target_: fwstab.motion.flow.dis.DISFlow
preset: fast
