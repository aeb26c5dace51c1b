# fwstab live source=<file | clip folder | - | udp/rtsp URL | RTP .sdp | /dev/videoN> imu=<udp://host:port | serial | - |
#   mavlink:<connection> | log file> out=<file.mp4|.mkv|.mov|.ts | - | udp://host:port | rtp://host:port> lens=<profile>
# Stabilizes a live video + IMU stream frame by frame with a bounded latency (fwstab.live): each frame is output
# L = method.lookahead frames after it arrived (plus the work), at one fixed zoom.
#   IMU packets: one sample per line / datagram, "t,gx,gy,gz[,ax,ay,az]" (s on the sender's clock, rad/s, m/s^2).
#   Replay: source=<video or clip folder> imu=<its log> (or a clip folder alone) realtime=true feeds the recording
#   and its log at their real pace; without realtime as fast as it goes.
defaults:
  - hydra: tool
  - method: causal        # the live path's time constant and look-ahead (method.lookahead = L frames); method=model:
                          # the online network frame by frame (the shipped online weights unless method.checkpoint=;
                          # an offline network is refused), L = model_lookahead
  - _self_

hydra:
  job:
    name: live

source: ???               # the video: a file or clip folder (a replay), - (stdin), a URL, an RTP stream's session
                          # description (stream.sdp: H.264 over RTP), a V4L2 device
source_format: null       # FFmpeg's input format when it cannot be probed (e.g. mpegts, v4l2)
imu: null                 # the IMU: udp://host:port (listen), /dev/ttyUSB0 or serial:///dev/ttyACM0?baud=921600,
                          # - (stdin), mavlink:<pymavlink connection, e.g. udpin:0.0.0.0:14550>, a log file;
                          # null = the clip folder's own imu.csv (replay)
out: ???                  # a file (.mp4 .mov .mkv .ts: finalised at the end, on Ctrl-C or SIGTERM too), - (MPEG-TS
                          # on stdout), udp://host:port (MPEG-TS) or rtp://host:port (H.264 over RTP; out_sdp=)
overwrite: false
lens: null                # live source: Gyroflow lens profile .json, db:<file>, or {model, fx, fy, cx, cy, dist}
                          # (required); replay: as fwstab stabilize (a clip folder has its own)
orientation: null         # IMU-to-camera axes (Gyroflow string); null = XYZ live, the clip's / format's on replay;
                          # auto (with sync.mode=auto): chosen by the start-up sync among the 24 (fwstab.live.sync;
                          # the frames before it unstabilized)
readout: null             # s, rolling-shutter readout; null = the lens profile's / the clip's (0 when unknown)
time_offset: null         # s, t_video = t_imu + time_offset (the start value with sync=auto); null = 0 / meta.yaml's
realtime: false           # replay: feed the recording and its log at their real pace (else as fast as it goes)
stall_s: 2.0              # a live source silent this long has ended (the output is closed)
output_size: null         # [width, height]; null = the input's
zoom: 1.15                # the fixed zoom of the output (> 1 crops in); no whole-clip zoom pass exists live
path: adaptive            # adaptive: the output stays inside the source at this zoom (crop); plain: the
                          # method's own stream (replayed: the same path as fwstab stabilize stream_path=true
                          # warp/zoom=fixed with this zoom; frames whose crop leaves the source only counted)
model_lookahead: null     # method=model: frames each output waits (null = the network's least: 3 for the online
                          # weights, its flow / IMU look-ahead, the prior's values at its two look-ahead steps then
                          # provisional; 5: every input final, the offline method=model path, fwstab.live.model);
                          # path=adaptive keeps its output inside the crop (crop), path=plain only counts the
                          # frames whose crop leaves the source
speed_ref: 3.0            # rad/s, the speed-adaptive filter (crop=clamp: the path; keeper: its anchor): the time
                          # constant is divided by 1 + |pan speed| / speed_ref (0 = fixed)
speed_tau: 0.5            # s: the pan speed is the real camera's angular velocity low-passed over this
pull: 1.0                 # the filter's own state keeps within this share of the crop budget (feedback; a
                          # smaller share leaves the output more room and follows the real camera's jitter more)
safety: 0.9               # share of the crop's slack the (linearised) budget uses
crop: keeper              # path=adaptive, how the output is kept inside the crop: keeper (fwstab.live.crop): the
                          # method's own path (method=model: the network's) pulled toward a crop-aware causal path
                          # of the real camera (anchor_tau) by a share that rises before the boundary (the L-frame
                          # look-ahead) and falls back slowly (release_s); clamp: the least pull toward the real
                          # camera per frame (it passes the shake through at the boundary; method=causal: the
                          # speed-adaptive filter with its own state feedback). keeper over clamp on seeds
                          # 1000..1004, zoom 1.15 / 1.25: model +4.7 / +2.5 dB, causal +0.6 / +0.7 dB attenuation
anchor_tau: 0.25          # s, crop=keeper: the anchor's time constant (speed_ref, speed_tau, pull as the path's)
keep_share: 1.0           # crop=keeper: the output keeps within this share of the crop budget
release_s: 0.6            # s, crop=keeper: the time constant the pull falls back with (0: the least pull per frame)
imu_wait_s: 0.02          # s after a frame arrives to wait for the IMU to cover it; then it is bridged (imu_bridge;
                          # while bridging with no new sample, the next frames do not wait)
imu_bridge: true          # a frame the IMU does not cover (after imu_wait_s, or inside a gap over bridge.gap_s)
                          # takes its rotation from the optical flow to the frame before (fwstab.live.bridge);
                          # false, or where the flow cannot tell: the last orientation is held
rows: 17                  # real-camera rows sampled per frame (rolling shutter)
lens_correction: 1.0      # 0..1, as fwstab stabilize's warp.lens_correction
kernel: auto              # warp kernel: auto | native | opencv
map_step: auto            # as fwstab stabilize's warp.map_step / warp.map_sparse
map_sparse: auto
path_file: true           # a file output also gets <out stem>.path.npz (t, q_real, q_virtual: fwstab evaluate)
out_sdp: null             # out=rtp://host:port: write its session description here for the receivers (null: logged)
status: null              # the live status line: null = on a terminal (or FWSTAB_PROGRESS=1), true, false
encoder:
  codec: libx264          # tune=zerolatency: no B-frames, one packet per frame at once
  preset: ultrafast
  crf: 20
  threads: 0
sync:
  mode: config            # config: time_offset (or meta.yaml's) throughout; auto: estimated from optical flow after
                          # startup_s, then re-estimated every every_s on the last window_s (clock drift tracked)
  startup_s: 2.0
  search_s: 0.3           # s, the start-up search around time_offset
  every_s: 2.0
  window_s: 4.0
  track_s: 0.03           # s, the tracking search around the offset in use
  slew: 0.005             # s per s of video: how fast the offset in use follows a new estimate
  min_confidence: 0.5     # estimates below it are kept out
  width: 320              # px, the flow's working width
  stride: 2               # every stride-th frame pair is measured
bridge:                   # imu_bridge=true (fwstab.live.bridge; docs/research/live-gaps.md)
  gap_s: 0.02             # s, a step between IMU samples beyond which the flow bridges it (shorter: the rate
                          # interpolated between its two ends)
  max_s: 2.0              # s, a gap bridged for longer is held from there (an IMU that stopped)
  width: 320              # px, the flow's working width
  preset: ultrafast       # DIS preset ...
  finest_scale: 1         # ... and its finest pyramid level (the preset's 2 underestimates the rotation)
  step: 4                 # px between the flow samples the rotation is fitted to
  texture: 2.0            # gray levels per px: a sample's gradient for it to count as textured
  mask_flat: true         # the flat samples (of the first frame of a pair) left out of the rotation's fit
  min_points: 60          # textured samples each frame of a pair needs; fewer, a fit under min_inliers of
  min_inliers: 0.5        # inliers, or a non-finite one: the frame is held
  lk: 0                   # px, a Lucas-Kanade refinement window of the samples' flow (0: none)
mavlink:                  # imu=mavlink:...: which IMU, and RAW_IMU's scales (without them RAW_IMU is skipped)
  imu_id: 0
  raw_gyro_scale: null    # rad/s per unit
  raw_accel_scale: null   # m/s^2 per unit
