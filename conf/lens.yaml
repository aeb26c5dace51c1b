# fwstab lens search="gopro hero5 black" [width=1920 height=1080 fps=59.94] [limit=10]
# The shipped Gyroflow lens-profile database (fwstab/io/lens_profiles.json.xz): list the candidates for a camera,
# best first, as lens=auto would rank them; build=<gyroflow tarball> rebuilds the index from the database.
defaults:
  - hydra: default
  - _self_

hydra:
  job:
    name: lens

search: null        # words to match (brand, model, lens, setting, note, file name), e.g. "dji o3 4k"
brand: null         # the profile's brand exactly (case-insensitive), e.g. GoPro
width: null         # the video's size: only profiles of its aspect ratio, the exact size first
height: null
fps: null           # closer frame rates rank higher
limit: 10
show: false         # also print the best match's intrinsics, readout and file
build: null         # path of gyroflow-lens-profiles.tar.xz: rebuild the shipped index from it
source: ""          # with build: where the database came from (recorded in the index)
