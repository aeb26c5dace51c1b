# No faults: every file is the clean generator's, byte for byte (fwstab.synth.faults).
family: none
