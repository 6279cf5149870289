#!/usr/bin/env python3
"""Vertical misalignment of a rectified Middlebury pair, measured densely (not a test;
docs/pair.md, session 16): at textured pixels where the ground truth is smooth, a 15x15 window
of the left image is matched by ZNCC against the right image at the ground-truth disparity,
shifted vertically over +-1 px in 0.05 px steps (parabola through the peak). Prints the median
shift, the plane fitted to the shifts (a + b x + c y) and the median per image block, to check
the keypoint fit of `rectification.vertical_alignment` (stats.json) against.
Usage: benchmarks/row_misalignment.py SCENE LEFT RIGHT DISPARITY SCALE
  e.g. benchmarks/row_misalignment.py teddy imL.png imR.png disp2.png 4   (tests/data/middlebury)
Needs python3 with OpenCV and numpy (Debian python3-opencv)."""
import os
import sys

import cv2
import numpy as np

name, left_name, right_name, gt_name, scale = sys.argv[1:6]
base = os.path.join(os.path.dirname(__file__), "..", "tests", "data", "middlebury", name)
L = cv2.imread(os.path.join(base, left_name), 0).astype(np.float32)
R = cv2.imread(os.path.join(base, right_name), 0).astype(np.float32)
G = cv2.imread(os.path.join(base, gt_name), -1).astype(np.float32) / float(scale)
h, w = L.shape
rad = 7
shifts = np.arange(-1.0, 1.01, 0.05)
res = []
for y in range(20, h - 20, 6):
    for x in range(60, w - 20, 6):
        win = G[y - rad:y + rad + 1, x - rad:x + rad + 1]
        if G[y, x] <= 0 or win.min() <= 0 or win.max() - win.min() > 1.0:
            continue
        T = L[y - rad:y + rad + 1, x - rad:x + rad + 1]
        if T.std() < 8:
            continue
        X, Y = np.meshgrid(np.arange(-rad, rad + 1) + x, np.arange(-rad, rad + 1) + y)
        scores = []
        for dy in shifts:
            W = cv2.remap(R, (X - win).astype(np.float32), (Y + dy).astype(np.float32),
                          cv2.INTER_CUBIC)
            a, b = T - T.mean(), W - W.mean()
            scores.append((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum() + 1e-9))
        scores = np.array(scores)
        k = int(scores.argmax())
        if k == 0 or k == len(shifts) - 1 or scores[k] < 0.9:
            continue
        c = scores[k - 1] - 2 * scores[k] + scores[k + 1]
        sub = 0.5 * (scores[k - 1] - scores[k + 1]) / c if c < 0 else 0.0
        res.append((x, y, shifts[k] + sub * 0.05))
res = np.array(res)
print(f"{name}: {len(res)} pixels, median shift {np.median(res[:, 2]):+.3f} px")
A = np.c_[np.ones(len(res)), res[:, 0], res[:, 1]]
plane = np.linalg.lstsq(A, res[:, 2], rcond=None)[0]
print("  plane a %+.3f px, b %+.5f px/column, c %+.5f px/row" % tuple(plane))
for yb in range(0, h, h // 3):
    cells = []
    for xb in range(0, w, w // 4):
        s = (res[:, 0] >= xb) & (res[:, 0] < xb + w // 4) & (res[:, 1] >= yb) & (res[:, 1] < yb + h // 3)
        cells.append("%+.3f (%d)" % (np.median(res[s, 2]), s.sum()) if s.sum() else "   -   ")
    print("  " + "  ".join(cells))
