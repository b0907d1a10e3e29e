"""The Python bindings: tracking on fixture frames, results equal to the command line's, bad
input raising clear exceptions, and the GIL released while tracking.

Run: pytest engine/python/tests (in a virtual environment with regtrack installed; the
command-line comparisons need the regtrack binary: REGTRACK_BIN, or target/release/regtrack).
"""
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import regtrack

ROOT = Path(__file__).resolve().parents[3]
GRAVEL = ROOT / "fixtures/images/gravel.png"
COINS = ROOT / "fixtures/datasets/folder/coins"


def regtrack_bin():
    candidates = [os.environ.get("REGTRACK_BIN")]
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(Path(os.environ["CARGO_TARGET_DIR"]) / "release/regtrack")
    candidates.append(ROOT / "target/release/regtrack")
    for c in candidates:
        if c and Path(c).is_file():
            return str(c)
    pytest.fail("no regtrack binary: build it with `cargo build --release -p regtrack` or set REGTRACK_BIN")


def shifted_frames(n=6, step=(1, 1)):
    """Crops of gravel.png, each `step` px further right and down: content moves by -step."""
    src = regtrack.load_gray(GRAVEL)
    h, w = src.shape[0] - 2 * n, src.shape[1] - 2 * n
    return [src[k * step[1] : k * step[1] + h, k * step[0] : k * step[0] + w] for k in range(n)]


def square(x, y, s):
    return np.array([[x, y], [x + s, y], [x + s, y + s], [x, y + s]], float)


def test_load_gray_matches_the_image():
    img = regtrack.load_gray(GRAVEL)
    assert img.dtype == np.float32 and img.shape == (512, 512)
    assert 0 <= img.min() and img.max() <= 255 and img.std() > 10
    with pytest.raises(regtrack.FileError, match="no-such.png"):
        regtrack.load_gray(ROOT / "no-such.png")


def test_points_follow_a_known_shift_and_keep_ids():
    frames = shifted_frames()
    pt = regtrack.PointTracker("klt,window=15")
    assert pt.config == "klt,window=15"
    pt.next_frame(frames[0])
    ids = pt.detect(300, min_distance=7.0)
    assert ids.dtype == np.uint64 and list(ids) == list(range(300)) and len(pt) == 300
    start = pt.positions.copy()
    assert start.shape == (300, 2)
    for k, f in enumerate(frames[1:], 1):
        pt.next_frame(f)
        r = pt.results()
        assert r["position"].shape == (len(r["id"]), 2) and len(r["status"]) == len(r["id"])
        assert set(r["status"]) <= {"converged", "max_iterations", "left_image", "flat", "low_correlation", "diverged"}
        assert list(r["ok"]) == [s in ("converged", "max_iterations") for s in r["status"]]
        assert np.all(np.isin(pt.ids, r["id"][r["ok"]])) and len(pt) == int(r["ok"].sum())
    final = dict(zip(pt.ids.tolist(), pt.positions))
    errors = np.array([np.hypot(*(final[i] - (start[i] - 5.0))) for i in final])
    # Frame to frame, a few weakly textured windows drift by a fraction of a pixel in 5 frames
    # (measured: 6 of 291 beyond 0.05 px, the worst 0.83 px); the rest are exact.
    assert len(final) >= 280 and np.median(errors) < 0.005, (len(final), np.median(errors))
    assert (errors < 0.05).mean() >= 0.95 and errors.max() < 1.5, np.sort(errors)[-10:]
    # New corners get new ids and keep away from the live ones.
    new = pt.detect(50, min_distance=7.0)
    assert new[0] == 300
    pt.remove(int(new[0]))
    with pytest.raises(regtrack.UnknownIdError, match="300"):
        pt.remove(300)


def test_patches_and_a_single_tracker_follow_a_known_shift():
    frames = shifted_frames()
    b = regtrack.TrackerBatch("esm/ssd/homography")
    b.next_frame(frames[0])
    quads = [square(40 + 60 * i, 60 + 50 * (i % 3), 40) for i in range(6)]
    ids = [b.add(q) for q in quads]
    assert ids == list(range(6)) and b.result(0)["status"] == "initialized"
    b.remove(3)
    for f in frames[1:]:
        b.next_frame(f)
    r = b.results()
    assert r["corners"].shape == (5, 4, 2) and list(r["id"]) == [0, 1, 2, 4, 5] and all(r["ok"])
    for i, c in zip(r["id"], r["corners"]):
        assert np.abs(c - (quads[i] - 5.0)).max() < 0.05, (i, c)
    b.set_corners(0, quads[0])
    assert b.result(0)["status"] == "initialized"
    t = regtrack.Tracker("iclk/ssd/affine")
    with pytest.raises(regtrack.NoFrameError):
        t.update(frames[1])
    t.initialize(frames[0], quads[1])
    for f in frames[1:]:
        out = t.update(f)
    assert out["ok"] and np.abs(out["corners"] - (quads[1] - 5.0)).max() < 0.05


def adversarial_frames():
    """Good frames (content moving 1 px left and up each) with frames without the object, and
    one of another size, between them: (what, frame, shift of the content or None)."""
    good = shifted_frames(n=7)
    h, w = good[0].shape
    rng = np.random.default_rng(7)
    return [
        ("good", good[0], 0),
        ("good", good[1], 1),
        ("black", np.zeros((h, w), np.uint8), None),
        ("good", good[2], 2),
        ("saturated", np.full((h, w), 255, np.uint8), None),
        ("good", good[3], 3),
        ("noise", rng.integers(0, 256, (h, w), dtype=np.uint8), None),
        ("good", good[4], 4),
        ("another size", np.zeros((h + 10, w), np.uint8), None),
        ("good", good[6], 6),
    ]


@pytest.mark.parametrize("spec", ["esm/ncc/homography", "lmes", "pffc", "(iclk/ssd | fclk/ssd),combine=median"])
def test_frames_without_the_object_fail_and_tracking_resumes(spec):
    b = regtrack.TrackerBatch(spec)
    quads = [square(60, 60, 60), square(250, 200, 70)]
    before = None
    for k, (what, frame, shift) in enumerate(adversarial_frames()):
        if what == "another size":
            with pytest.raises(regtrack.ImageError, match="the patch tracker's current frame"):
                b.next_frame(frame)
            assert np.array_equal(b.results()["corners"], before)
            continue
        b.next_frame(frame)
        if k == 0:
            for q in quads:
                b.add(q)
            before = b.results()["corners"].copy()
            continue
        r = b.results()
        assert np.isfinite(r["corners"]).all()
        if shift is None:
            assert not any(r["ok"]), (what, list(r["status"]))
            assert np.abs(r["corners"] - before).max() < 1e-9
        else:
            for i, q in enumerate(quads):
                if not r["ok"][i]:
                    b.set_corners(i, q - shift)
        before = b.results()["corners"].copy()
    r = b.results()
    assert all(r["ok"]), list(r["status"])
    for c, q in zip(r["corners"], quads):
        assert np.abs(c - (q - 6.0)).max() < 1.0, c


def test_the_appearance_check_is_what_fails_a_noise_frame():
    frames = adversarial_frames()
    statuses = {}
    for bar in (0.25, None):
        b = regtrack.TrackerBatch("esm/ncc/homography", min_zncc=bar)
        b.next_frame(frames[0][1])
        b.add(square(60, 60, 60))
        b.next_frame(frames[6][1])
        statuses[bar] = b.result(0)["status"]
    assert statuses[0.25] == "mismatch" and statuses[None] in ("converged", "max_iterations"), statuses
    with pytest.raises(regtrack.ConfigError, match="min_zncc"):
        regtrack.TrackerBatch("iclk/ssd", min_zncc=2.0)
    t = regtrack.Tracker("esm/ncc/homography", min_zncc=None)
    t.initialize(frames[0][1], square(60, 60, 60))
    assert t.update(frames[6][1])["ok"]


def test_points_through_frames_without_the_object():
    pt = regtrack.PointTracker()
    for k, (what, frame, shift) in enumerate(adversarial_frames()):
        if what == "another size":
            with pytest.raises(regtrack.ImageError):
                pt.next_frame(frame)
            continue
        pt.next_frame(frame)
        if k == 0 or (shift is not None and len(pt) < 100):
            pt.detect(200 - len(pt))
        assert np.isfinite(pt.positions).all()
    assert len(pt) >= 100


def read_cli_points(path):
    rows = {}
    for line in Path(path).read_text().splitlines()[1:]:
        frame, pid, x, y, status = line.split()
        rows[(frame, int(pid))] = (float(x), float(y), status)
    return rows


def test_point_tracks_equal_the_command_line(tmp_path):
    out = tmp_path / "tracks.txt"
    cmd = [regtrack_bin(), "track-points", str(COINS), "--detect", "60", "--redetect", "60", "--out", str(out), "-q"]
    subprocess.run(cmd, check=True, capture_output=True)
    cli = read_cli_points(out)
    files = sorted(COINS.glob("frame*.jpg"))
    pt = regtrack.PointTracker("klt")
    mine = {}
    for k, f in enumerate(files):
        pt.next_frame(regtrack.load_gray(f))
        r = pt.results()
        for i, p, s in zip(r["id"], r["position"], r["status"]):
            mine[(f.name, int(i))] = (p[0], p[1], s)
        before = set(pt.ids.tolist())
        if len(pt) < 60:
            pt.detect(60 - len(pt), min_distance=7.0)
        status = "initial" if k == 0 else "detected"
        for i, p in zip(pt.ids, pt.positions):
            if int(i) not in before:
                mine[(f.name, int(i))] = (p[0], p[1], status)
    assert mine.keys() == cli.keys()
    for key, (x, y, s) in cli.items():
        mx, my, ms = mine[key]
        assert ms == s and abs(mx - x) <= 5.1e-5 and abs(my - y) <= 5.1e-5, (key, cli[key], mine[key])


def test_patch_tracks_equal_the_command_line(tmp_path):
    out = tmp_path / "corners.txt"
    init = [48, 36, 144, 36, 144, 108, 48, 108]
    cmd = [regtrack_bin(), "track", str(COINS), "--config", "esm/ncc/homography", "--init", ",".join(map(str, init)), "--out", str(out), "-q"]
    subprocess.run(cmd, check=True, capture_output=True)
    rows = [line.split() for line in out.read_text().splitlines()[1:]]
    files = sorted(COINS.glob("frame*.jpg"))
    t = regtrack.Tracker("esm/ncc/homography")
    t.initialize(regtrack.load_gray(files[0]), np.array(init, float).reshape(4, 2))
    assert len(rows) == len(files)
    for f, row in zip(files[1:], rows[1:]):
        assert row[0] == f.name
        got = t.update(regtrack.load_gray(f))["corners"].ravel()
        want = np.array(row[1:9], float)
        assert np.abs(got - want).max() <= 5.1e-6, (f.name, got, want)


@pytest.mark.parametrize(
    "frame, exc, words",
    [
        (np.zeros((40, 50)), TypeError, "dtype is float64"),
        (np.zeros((40, 50), np.int32), TypeError, "dtype is int32"),
        (np.zeros((40, 50, 3), np.uint8), ValueError, "expected a 2-D gray image"),
        (np.zeros(50, np.uint8), ValueError, "expected a 2-D gray image"),
        (np.zeros((40, 100), np.uint8)[:, ::2], ValueError, "not contiguous"),
        (np.zeros((50, 40), np.float32).T, ValueError, "not contiguous"),
        ([[1, 2], [3, 4]], TypeError, "expected a numpy array"),
        (np.zeros((1, 50), np.uint8), regtrack.ImageError, "smaller than 2x2"),
        (np.full((40, 50), np.nan, np.float32), regtrack.ImageError, "NaN"),
    ],
)
def test_bad_frames_raise_clear_exceptions(frame, exc, words):
    for tracker in (regtrack.PointTracker(), regtrack.TrackerBatch("iclk/ssd")):
        with pytest.raises(exc, match=words):
            tracker.next_frame(frame)
    with pytest.raises(exc, match=words):
        regtrack.Tracker().initialize(frame, square(5, 5, 20))


def test_bad_configs_points_corners_and_order():
    with pytest.raises(regtrack.ConfigError, match="must be odd"):
        regtrack.PointTracker("klt,window=4")
    with pytest.raises(regtrack.ConfigError, match="nonsense"):
        regtrack.TrackerBatch("esm/nonsense")
    assert issubclass(regtrack.ConfigError, regtrack.RegtrackError)
    frames = shifted_frames(2)
    pt = regtrack.PointTracker()
    with pytest.raises(regtrack.NoFrameError):
        pt.add(np.array([[10.0, 10.0]]))
    pt.next_frame(frames[0])
    with pytest.raises(ValueError, match=r"expected \(N, 2\)"):
        pt.add(np.zeros((3, 3)))
    with pytest.raises(regtrack.InvalidArgumentError, match="point 1"):
        pt.add(np.array([[10.0, 10.0], [-1.0, 5.0]]))
    with pytest.raises(regtrack.InvalidArgumentError, match="min_distance"):
        pt.detect(5, min_distance=-1.0)
    assert list(pt.add([[10, 10], [20.5, 30]])) == [0, 1], "lists and integer arrays convert"
    with pytest.raises(regtrack.ImageError, match="30x20"):
        pt.next_frame(np.zeros((20, 30), np.uint8))
    pt.next_frame(frames[1])
    assert len(pt.results()["id"]) == 2, "tracking resumes after a frame of another size"
    b = regtrack.TrackerBatch("esm/ncc")
    b.next_frame(frames[0])
    with pytest.raises(ValueError, match=r"expected \(4, 2\)"):
        b.add(np.zeros((3, 2)))
    with pytest.raises(regtrack.InvalidArgumentError, match="degenerate"):
        b.add(np.array([[10, 10], [50, 50], [50, 10], [10, 50]], float))
    with pytest.raises(regtrack.InvalidArgumentError, match="not inside"):
        b.add(square(480, 480, 40))
    flat = regtrack.TrackerBatch("esm/ncc")
    flat.next_frame(np.full((60, 60), 90, np.uint8))
    with pytest.raises(regtrack.TexturelessError):
        flat.add(square(10, 10, 30))
    with pytest.raises(regtrack.UnknownIdError):
        b.result(7)


def test_crops_are_read_in_place_and_track_like_copies():
    frames = shifted_frames(3)
    assert not frames[1].flags["C_CONTIGUOUS"], "a crop is a strided view"
    a, b = regtrack.PointTracker(), regtrack.PointTracker()
    for t, fs in ((a, frames), (b, [np.ascontiguousarray(f) for f in frames])):
        t.next_frame(fs[0])
        t.detect(100)
        for f in fs[1:]:
            t.next_frame(f)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.ids, b.ids)
    u8 = [np.round(f).astype(np.uint8) for f in frames]
    c = regtrack.PointTracker()
    c.next_frame(u8[0])
    assert len(c.detect(100)) == 100


def track_points(frames, n):
    pt = regtrack.PointTracker("klt,par=seq")
    pt.next_frame(frames[0])
    pt.detect(n, min_distance=3.0)
    for f in frames[1:]:
        pt.next_frame(f)
    return pt.ids.copy(), pt.positions.copy()


def test_two_python_threads_track_concurrently_and_the_gil_is_released():
    frames = shifted_frames(8)
    want = track_points(frames, 3000)
    results = [None, None]

    def work(i):
        results[i] = track_points(frames, 3000)

    # Python code runs while the trackers track: a third thread stamps the time while the two
    # tracking threads are inside next_frame; with the GIL held, no stamp could fall inside a call.
    stamps, calls, stop = [], [], threading.Event()

    def stamper():
        while not stop.is_set():
            stamps.append(time.perf_counter())
            time.sleep(0.0005)

    pt = regtrack.PointTracker("klt,par=seq")
    pt.next_frame(frames[0])
    pt.detect(20000, min_distance=1.0)
    s = threading.Thread(target=stamper)
    s.start()
    time.sleep(0.01)
    for f in frames[1:4]:
        t0 = time.perf_counter()
        pt.next_frame(f)
        calls.append((t0, time.perf_counter()))
    workers = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    stop.set()
    s.join()
    inside = [t for t in stamps for a, b in calls if a < t < b]
    assert len(inside) >= 10, f"{len(inside)} stamps inside {[(b - a) for a, b in calls]} s of tracking"
    for ids, pos in results:
        assert np.array_equal(ids, want[0]) and np.array_equal(pos, want[1])
