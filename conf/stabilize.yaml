# fwstab stabilize input=<clip dir | video> method=<name> out=<file.mp4>   (SPEC 5.8, 9)
#   a bare video also needs imu=<csv t,gx,gy,gz (SI, camera axes) | .gcsv> lens=<Gyroflow lens .json | {...}>
#   methods: gyroflow_default plain3d lowpass causal optimal fixed none flow_only model vidstab (conf/method/); zoom: warp/zoom=adaptive|fixed
# Many flights: fwstab stabilize input=<folder | 'glob'> out=<folder> [hydra/launcher=joblib hydra.launcher.n_jobs=2 | hydra/launcher=slurm]
#   a folder without meta.yaml (videos + logs beside them, clip folders, a dataset root) or a glob ('flights/*.mp4',
#   '**' recursive) is a batch: one Hydra job per flight (-m implied; the basic launcher runs them one after
#   another) -> <out>/<name>.mp4 (+ .path.npz/.png, .sbs.mp4) each, <out>/summary.csv + summary.md, a table;
#   exit status 1 when any flight failed (its row has the one-line error; the others go on).
#   a video's log: beside it, same stem, .gcsv .csv .bbl .bfl .bin .log (flight1.mp4 + flight1.gcsv); none = the
#   video's own motion data; two = that flight fails. imu= is refused in a batch; lens= applies to every video
#   (refused with clip folders); every other key applies to every flight. Rules: fwstab.stabilize.batch
defaults:
  - hydra: tool
  - method: gyroflow_default
  - warp/zoom: adaptive
  - _self_

hydra:
  job:
    name: stabilize

input: ???                # a clip folder (SPEC 3), or a video file (then imu= and lens=); a batch: any other
                          # folder, or a glob (see the top)
imu: null                 # bare video: the IMU log (.gcsv, plain csv, Betaflight .bbl/.bfl/.csv, ArduPilot .bin/.log);
                          # null = the video's own motion data (GoPro, Sony, Insta360, DJI, ... via telemetry-parser)
frames: null              # with a plain csv imu=: its frames.csv (frame index, start time on the log's clock), e.g. a phone's
lens: null                # bare video: Gyroflow lens-profile .json, auto (the shipped lens database, for the camera
                          # the file's metadata names; else a default 75 deg field of view, with a warning),
                          # db:<file> (fwstab lens search=...), or {model, fx, fy, cx, cy, dist};
                          # null = auto when the metadata names the camera (IMU-free methods: always)
orientation: null         # IMU-to-camera axes (Gyroflow string); null = meta.yaml's, the format's / camera's own,
                          # else chosen by the sync search over the 24 orientations (refused when none is clearly best)
readout: null             # s, rolling-shutter frame readout; null = meta.yaml's / the lens profile's
time_offset: null         # s, t_video = t_imu + time_offset; null = see sync
sync: auto                # auto: offset from the prepare cache or estimated from optical flow over the whole flight
                          # (drift and steps of the log's clock too: fwstab.motion.clock_sync); meta: meta.yaml's
sync_window_s: 10         # sync=auto estimating: decode this many seconds of frames, as windows spread over the video
                          # (a video under 3 s: its first this many seconds); null = all of it
repair: auto              # auto: gyro faults inside the video (saturation, dropouts, vibration bursts) repaired from the
                          # video's frame rotations, repaired spans shaded in the path plot; off: the gyro as logged
sync_pairs: 300           # ... measuring at most ~this many frame pairs, spread evenly (every 2nd at 60 fps over 10 s:
                          # as accurate on 20 s clips, half the flow; docs/research/sync-and-flow-preset.md); null = every pair
out: ???                  # the stabilized video (H.264); refused if it exists unless overwrite=true; a batch:
                          # the output folder (created; refused when it holds an input)
overwrite: false
allow_partial: false      # IMU shorter than the video: stabilize only the covered frames (else an error)
allow_eis: false          # go on although the video looks stabilized in the camera (flow turns far less than the gyro)
coverage_tolerance: null  # s the IMU may miss at each end; null = two IMU sample periods
output_size: null         # [width, height], same aspect as the input; null = the input's size
audio: true               # remux the input's audio (no re-encoding)
side_by_side: false       # also write <out stem>.sbs.mp4: input | output
side_by_side_scale: 0.5   # each half scaled by this
path_plot: true           # also write <out stem>.path.png: real and virtual camera per axis
stream_path: false        # true: plan, zoom and maps chunk by chunk inside the transcode where the method allows
                          # it (a bounded look-ahead: method=causal); same output (fwstab.stabilize.stream), as
                          # fast (18.4 vs 18.0 s on a 20 s 1080p clip); the live mode's path. Off by default: the
                          # zoom limit's re-plans (warp.zoom.max_zoom) need the whole clip
queue_size: 4             # frames buffered between the pipeline's threads
horizon_lock: 0.0         # 0..1: remove this share of the virtual camera's roll about its optical axis relative to
                          # gravity (accelerometer + gyro, VQF); 1 = a level horizon. IMU methods only
pitch_lock: 0.0           # 0..1: likewise the optical axis' elevation (1 = always looking at the horizon)
opencv_threads: 1         # OpenCV threads while transcoding (the pipeline's stages already overlap); null = leave
torch_threads: 1          # torch's intra-op threads while transcoding, where torch is loaded (method=model; the coarse
                          # maps are numpy, a classical run never imports torch): the app already runs torch on 1
                          # thread unless OMP_NUM_THREADS is set; this holds it for the transcode whatever the caller
                          # set (spinning OpenMP threads beside the decoder and encoder cost CPU); null = leave
warp:
  kernel: auto            # native: C kernel warping from the coarse map (AVX2; ~3x faster than dense maps +
                          # remap); opencv: dense maps + cv2.remap; auto: native when built with AVX2, else opencv
  rows: 17                # real-camera rows sampled per frame (rolling shutter), interpolated between
  map_step: auto          # px coarse-map grid (multiple of 4) upsampled bilinearly; auto = 16 at 1920 wide,
                          # scaled with the width (keeps the map error ~0.04 px)
  map_sparse: auto        # the geometry is evaluated on every n-th coarse point and interpolated to the grid by
                          # cubic Lagrange (as accurate, 5x cheaper); auto = ~width/30 px apart (4 at 1080p/16)
  fixed_point: false      # opencv kernel: CV_16SC2 maps (cv2.convertMaps); false = float maps (measured faster, OpenCV 5)
  batch: 8                # frames per coarse-map batch
  lens_correction: 1.0    # 0..1 (Gyroflow's slider): 1 = rectilinear output; 0 = the input's own lens projection
                          # (only rotation and rolling shutter corrected); in between a blend of the two radii
encoder:
  codec: libx264
  preset: veryfast        # x264 preset (ultrafast .. veryslow)
  crf: 18                 # x264 constant rate factor (lower = better)
  threads: 0              # 0 = the encoder's default (all cores)
batch:                    # set by the batch mode's multirun: the batch (its plan under <out>/.fwstab-batch/<id>/)
  id: null                # and the index of the flight this job stabilizes. By hand, batch.id=<id> alone writes
  item: null              # the summary of a batch whose launching process died (its finished flights' rows)
