# fwstab lens search="gopro hero5 black" [width=1920 height=1080 fps=59.94] [limit=10]
# The shipped Gyroflow lens-profile database (fwstab/io/lens_profiles.json.xz): free-text search; with brand= camera=
# width= height= (or input=<camera file>) the profiles of exactly that camera, as lens=auto ranks them;
# build=<gyroflow tarball> rebuilds the index from the database.
defaults:
  - hydra: tool
  - _self_

hydra:
  job:
    name: lens

search: null        # words to match (brand, model, lens, setting, note, file name), e.g. "dji o3 4k"
brand: null         # the profile's brand exactly (case-insensitive), e.g. GoPro
camera: null        # with it: the camera model exactly (e.g. "HERO5 Black"), ranked as lens=auto ranks (needs the size)
setting: null       # with camera: the lens setting the file names (Wide, Medium, Narrow, Linear, SuperView, ...)
eis: null           # with camera: in-camera stabilization of the file (off, or on / its value, e.g. "HS Boost")
input: null         # a camera file (GoPro, ...): brand, model, setting, eis, size and fps from its metadata
width: null         # the video's size: only profiles of its aspect ratio, the exact size first
height: null
fps: null           # closer frame rates rank higher
limit: 10           # at most this many listed (0 = all)
show: false         # also print the best match's intrinsics, readout and file
build: null         # path of gyroflow-lens-profiles.tar.xz: rebuild the shipped index from it
source: ""          # with build: where the database came from (recorded in the index)
