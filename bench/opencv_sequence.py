"""A synthetic sequence made by an independent generator: OpenCV's warpPerspective.

regtrack's own synthetic sequences (`regtrack synth`, `synth::warp_image`) are warped and scored
with regtrack's own conventions (pixel centres at integer coordinates, corners UL, UR, LR, LL).
This script makes frames and ground truth with OpenCV instead, so a test that tracks them checks
those conventions against another implementation: frame k is `cv2.warpPerspective(src, H_k)`
(bilinear, pixel centres at integers, `dst(x) = src(H_k^-1 x)`), its ground truth the box's
corners through `cv2.perspectiveTransform` with `H_k`. Each `H_k` moves the four corners of the
box by independent N(0, sigma^2) offsets (`cv2.getPerspectiveTransform`), seeded.

Usage (bench/opencv_sequence runs it in the comparison virtual environment):
    python bench/opencv_sequence.py SRC OUT_DIR [--frames N] [--sigma S] [--seed K] [--size WxH]
Writes OUT_DIR/frame00001.png ... (frame 1 is the source crop itself) and
OUT_DIR/groundtruth.txt (MTF format).
"""
import argparse
import os

import cv2
import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("out")
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--sigma", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=19)
    ap.add_argument("--size", default="256x256")
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.split("x"))
    img = cv2.imread(a.src, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise SystemExit(f"{a.src}: not an image OpenCV reads")
    y0, x0 = (img.shape[0] - h) // 2, (img.shape[1] - w) // 2
    src = np.ascontiguousarray(img[y0 : y0 + h, x0 : x0 + w])
    # The box: the central 40 % of the frame, UL, UR, LR, LL.
    bx, by, bw, bh = round(0.3 * w), round(0.3 * h), round(0.4 * w), round(0.4 * h)
    box = np.array([[bx, by], [bx + bw, by], [bx + bw, by + bh], [bx, by + bh]], np.float64)
    rng = np.random.default_rng(a.seed)
    os.makedirs(a.out, exist_ok=True)
    rows = ["frame ulx uly urx ury lrx lry llx lly"]
    for k in range(a.frames):
        if k == 0:
            H = np.eye(3)
        else:
            moved = box + rng.normal(0.0, a.sigma, box.shape)
            H = cv2.getPerspectiveTransform(box.astype(np.float32), moved.astype(np.float32)).astype(np.float64)
        frame = cv2.warpPerspective(src, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        name = f"frame{k + 1:05d}.png"
        cv2.imwrite(os.path.join(a.out, name), frame)
        corners = cv2.perspectiveTransform(box.reshape(1, 4, 2), H).reshape(4, 2)
        rows.append(name + "".join(f" {v:.6f}" for v in corners.reshape(-1)))
    with open(os.path.join(a.out, "groundtruth.txt"), "w") as f:
        f.write("\n".join(rows) + "\n")
    print(f"{a.frames} frames of {w}x{h} from {a.src} (sigma {a.sigma} px, seed {a.seed}) -> {a.out}")


if __name__ == "__main__":
    main()
