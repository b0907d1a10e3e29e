"""regtrack: registration-based visual tracking over numpy arrays.

* ``PointTracker(config="klt")``: the klt point tracker of a SLAM / VIO front end, with point
  ids, Shi-Tomasi re-detection and per-point statuses.
* ``TrackerBatch(spec, min_zncc=0.25)``: many patches tracked by any tracker spec
  (``"esm/ncc/homography"``, ``"lmes"``, ``"pffc"``, ...). Each result is checked against the
  patch's last accepted appearance: below a ZNCC of ``min_zncc`` its status is ``mismatch``,
  without contrast ``flat`` (``min_zncc=None``: no check).
* ``Tracker(spec, min_zncc=0.25)``: one patch, ``initialize(frame, corners)`` then
  ``update(frame)``.
* ``load_gray(path)``: an image file as a float32 array (0..255).

Frames are 2-D ``uint8`` or ``float32`` arrays (height, width) with contiguous rows (a crop of
a larger array is fine). Tracking releases the GIL. Errors derive from ``RegtrackError``;
a wrong dtype raises ``TypeError``, a wrong shape or non-contiguous rows ``ValueError``.
"""
from ._regtrack import (
    ConfigError,
    FileError,
    ImageError,
    InvalidArgumentError,
    NoFrameError,
    PointTracker,
    RegtrackError,
    TexturelessError,
    Tracker,
    TrackerBatch,
    UnknownIdError,
    __version__,
    load_gray,
    simd_backend,
)

__all__ = [
    "ConfigError",
    "FileError",
    "ImageError",
    "InvalidArgumentError",
    "NoFrameError",
    "PointTracker",
    "RegtrackError",
    "TexturelessError",
    "Tracker",
    "TrackerBatch",
    "UnknownIdError",
    "__version__",
    "load_gray",
    "simd_backend",
]
