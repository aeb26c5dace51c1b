"""The stabilizing warp (SPEC 5.8): the geometry (:mod:`~fwstab.warp.core`, torch), coarse warp grids
(:mod:`~fwstab.warp.grid`), the backends that warp 4:2:0 frames from them (:mod:`~fwstab.warp.backends`:
OpenCV remap, the native C kernel) and the zoom policies (:mod:`~fwstab.warp.zoom`)."""
