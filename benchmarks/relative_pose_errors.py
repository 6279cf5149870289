#!/usr/bin/env python3
"""Per-step relative pose errors of a reefmesh trajectory against a synthetic dive's truth.

For each pair of consecutive poses in trajectory.txt (left camera to world), the pose of the
later left camera in the earlier one's frame is compared with the same from gt_poses.csv:
translation error (mm, camera axes x right, y down, z forward) and rotation error (degrees,
rotation vector about the camera axes), with the true step length. A translation error across
the view paired with a rotation about the other image axis, in the ratio of the altitude, is
the registration turning about a point on the floor (docs/map.md, session 23).

Usage: benchmarks/relative_pose_errors.py RUN_DIR DIVE_DIR   (python3, no packages)
"""
import csv
import math
import sys


def quat_to_matrix(qx, qy, qz, qw):
    return [[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
            [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
            [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]]


def mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def transpose(a):
    return [list(r) for r in zip(*a)]


def apply(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def relative(a, b):
    """Pose b in pose a's camera frame; poses are (R, t) camera to world."""
    (ra, ta), (rb, tb) = a, b
    return mul(transpose(ra), rb), apply(transpose(ra), [tb[i] - ta[i] for i in range(3)])


def rotation_vector_deg(r):
    c = max(-1.0, min(1.0, (r[0][0] + r[1][1] + r[2][2] - 1) / 2))
    angle = math.acos(c)
    if angle < 1e-12:
        return [0.0, 0.0, 0.0]
    k = angle / (2 * math.sin(angle))
    return [math.degrees(k * (r[2][1] - r[1][2])), math.degrees(k * (r[0][2] - r[2][0])),
            math.degrees(k * (r[1][0] - r[0][1]))]


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    run, dive = sys.argv[1], sys.argv[2]
    truth = {}
    with open(f'{dive}/gt_poses.csv') as f:
        for row in csv.DictReader(f):
            r = [[float(row[f'T{i}{j}']) for j in range(3)] for i in range(3)]
            truth[int(row['left_frame'])] = (r, [float(row[f'T{i}3']) for i in range(3)])
    estimate = []
    with open(f'{run}/trajectory.txt') as f:
        for line in f:
            if line.startswith('#') or not line.strip():
                continue
            v = line.split()
            estimate.append((int(float(v[0])), (quat_to_matrix(*map(float, v[5:9])),
                                                 list(map(float, v[2:5])))))
    print('frames     translation error mm (x y z)   rotation error deg (x y z)   true step mm')
    for (fa, a), (fb, b) in zip(estimate, estimate[1:]):
        r_est, t_est = relative(a, b)
        r_true, t_true = relative(truth[fa], truth[fb])
        dr = rotation_vector_deg(mul(transpose(r_true), r_est))
        dt = [1000 * (t_est[i] - t_true[i]) for i in range(3)]
        step = 1000 * math.sqrt(sum(x * x for x in t_true))
        print('%4d-%4d  %7.1f %7.1f %7.1f   %7.2f %7.2f %7.2f   %7.0f' % (fa, fb, *dt, *dr, step))


if __name__ == '__main__':
    main()
