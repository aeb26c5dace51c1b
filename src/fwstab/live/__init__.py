"""Live mode: a video and IMU stream stabilized frame by frame with a bounded latency (``fwstab live``).

:mod:`~fwstab.live.imu` (the packet format, readers, the ordering buffer), :mod:`~fwstab.live.track` (the gyro
integrated as it arrives), :mod:`~fwstab.live.path` (the causal paths and the crop budget),
:mod:`~fwstab.live.sync` (the offset at start-up and tracked), :mod:`~fwstab.live.video` (decode in, encode
out), :mod:`~fwstab.live.run` (the loop), :mod:`~fwstab.live.stats` (latency), :mod:`~fwstab.live.replay`
(recordings at their real pace, senders), :mod:`~fwstab.live.feed` (the app's inputs), :mod:`~fwstab.live.mavlink`.
"""
