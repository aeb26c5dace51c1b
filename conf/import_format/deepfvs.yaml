# One DeepFVS clip folder (imu=<folder>): gyro_log_*.txt, frame_timestamps_*.txt, ois_log_*.txt, calib.txt and
# the video (its only *.mp4, unless video= names one).
_target_: fwstab.data.importers.load_deepfvs
_partial_: true
width: null             # camera size when there is no video (default 1920)
height: null            # (default 1080)
exposure_shift: -0.5    # t_start = t_ns + exposure_shift * exposure_ns (the DeepFVS loader's -1/2)
