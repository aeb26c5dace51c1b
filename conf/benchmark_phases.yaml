# fwstab benchmark phases input=<clip dir | video> out=<file.mp4> [any fwstab stabilize option, e.g. method=model]
#   One fwstab stabilize run in this process with each phase timed (wall and CPU s): source, sync and its flow pass,
#   camera path, zoom guard, zoom, transcode, path plot and file, the model's preparation and network.
defaults:
  - stabilize
  - _self_

hydra:
  job:
    name: benchmark_phases

report: null              # the timeline as JSON; null = benchmark_phases.json in the run's folder
