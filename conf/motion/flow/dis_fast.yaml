# OpenCV DIS at its "fast" preset (every parameter of conf/motion/flow/dis.yaml left at the preset's value):
# the network's flow (train, prepare, benchmark). 1.4 ms per 320x180 frame pair against medium's 4.5
# (docs/research/sync-and-flow-preset.md), median error ~0.5 px against medium's ~0.3 (dis.yaml). The sync keeps medium: the
# preparation's sync pairs are recomputed with it (motion.prepare.sync_dis_preset), as is the app's sync=auto.
_target_: fwstab.motion.flow.dis.DISFlow
preset: fast
