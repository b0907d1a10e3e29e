"""Track 1,000 points and 100 patches through frames of a fixture image with regtrack.

    python engine/python/examples/track.py [IMAGE]

The frames are crops of IMAGE (default fixtures/images/gravel.png) taken 1 px further right and
0.5 px further down each frame (every other frame a whole pixel), so the content moves by a known
amount; the script prints how many points and patches were tracked and their errors against
that motion. Crops of the image array are views with a row stride: regtrack reads them in place.
"""
import sys
import time
from pathlib import Path

import numpy as np

import regtrack

ROOT = Path(__file__).resolve().parents[3]
image = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "fixtures/images/gravel.png"
src = regtrack.load_gray(image)
H, W = src.shape[0] - 24, src.shape[1] - 24
offsets = [(k, k // 2) for k in range(16)]  # (dx, dy) of frame k's crop
frames = [src[dy : dy + H, dx : dx + W] for dx, dy in offsets]

points = regtrack.PointTracker("klt")
patches = regtrack.TrackerBatch("esm/ssd/homography")
points.next_frame(frames[0])
patches.next_frame(frames[0])
ids = points.detect(1000, min_distance=5.0)
start = dict(zip(ids.tolist(), points.positions))
side, step = 28, (min(H, W) - 40) // 10
grid = [(20 + step * i, 20 + step * j) for j in range(10) for i in range(10)]
for x, y in grid:
    patches.add(np.array([[x, y], [x + side, y], [x + side, y + side], [x, y + side]], float))

busy = 0.0
for (dx, dy), frame in zip(offsets[1:], frames[1:]):
    t = time.perf_counter()
    points.next_frame(frame)
    patches.next_frame(frame)
    busy += time.perf_counter() - t

# Content at p in frame 0 is at p - (dx, dy) in the last frame.
dx, dy = offsets[-1]
alive = {i: p for i, p in zip(points.ids.tolist(), points.positions)}
err_p = [np.hypot(*(alive[i] - (start[i] - (dx, dy)))) for i in alive]
res = patches.results()
truth = np.array([[[x, y], [x + side, y], [x + side, y + side], [x, y + side]] for x, y in grid], float) - (dx, dy)
err_q = np.sqrt(((res["corners"] - truth) ** 2).sum(-1)).mean(-1)[res["ok"]]
print(f"regtrack {regtrack.__version__} ({regtrack.simd_backend()}): {len(frames)} frames of {W}x{H} from {image.name}")
print(f"points:  {len(ids)} detected, {len(alive)} tracked to the end, median error {np.median(err_p):.3f} px")
print(f"patches: {len(res['id'])} tracked, {int(res['ok'].sum())} ok at the end, mean corner error {err_q.mean():.3f} px")
print(f"tracking time: {1e3 * busy / (len(frames) - 1):.1f} ms per frame (points + patches)")
if len(ids) < 1000 or len(res["id"]) != 100:
    sys.exit("expected 1,000 points and 100 patches")
