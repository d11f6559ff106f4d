#!/usr/bin/python3
"""The caliscope rig: raycal against the plane-based calibration and caliscope's own (Table 5).

Runs `raycal calibrate VIDEOS --frames-to TMP/rig --board SPEC -o TMP/rig.json [--holdout N]` on
../shared/datasets/caliscope_4cam_charuco/calibration/extrinsic, then `raycal detect` of each camera
folder of TMP/rig (the same detector on the same frames: the detections the calibration used), and
on those detections the plane-based calibration: OpenCV per camera (cv2.calibrateCamera, the
standard 5-parameter model and the rational 8-parameter one) and cv2.stereoCalibrate with the
intrinsics fixed along a chain of pairs (the spanning tree from cam_0, the pair sharing most
instants first, as raycal's, calib/rig_calibrator.cc). caliscope's calibration is its config.toml
(intrinsics, 5 distortion parameters, extrinsics x_cam = R x_world + t).

Prints, as markdown (docs/evaluation.md, "The real rig"):
  - per pair of cameras: the relative rotation angle (degrees) and the distance between the optical
    centres (mm) of each method (raycal's centres: the least-squares points of its rays). The
    rotations in one convention of camera frame, raycal's (z along the image centre's ray): each
    OpenCV-model camera's frame turned into raycal's by the rotation that best maps its rays onto
    raycal's at raycal's calibrated pixels (printed with the RMS angle it leaves);
  - per camera: the reprojection RMS (px) of each method's rig on its training instants (every
    instant posed once over all cameras that see it, with that method's rig fixed; raycal's from
    its model), each camera alone (raycal's own model, cv2.calibrateCamera's RMS; caliscope's
    `error`, its intrinsic calibration from other recordings), and with --holdout N the held-out
    RMS on the same N instants raycal held out, posed the same way with the rig fixed.
caliscope calibrated its extrinsics from these very recordings: its "held-out" error is not held
out. Needs Debian's python3-opencv and python3-scipy (/usr/bin/python3). Without the dataset it says
so and exits 77 (skipped): the data is not in the repository.

Usage: tools/eval_rig_caliscope.py [--raycal build/bin/raycal] [--datasets /work/shared/datasets]
                                   [--holdout N]
"""

import argparse
import json
import math
import os
import re
import resource
import subprocess
import sys
import tempfile

BOARD = "charuco:4x5:0.054:0.0405:DICT_4X4_1000"  # 54 mm squares, markers 0.75 of a square
SQUARE_M = 0.054
POINT_COLS, POINT_ROWS = 3, 4  # the 4x5 squares' inner corners, id = row * 3 + col (calib/board.h)
MIN_POINTS = 6  # an image with fewer points is left out, as raycal does (kMinUsablePoints)
SIZE = (1280, 720)


def caliscope_cameras(config_path):
    """cam_id -> (K 3x3, distortion (5), cam_from_world 4x4, RMS error px) from config.toml."""
    import numpy as np
    text = open(config_path).read()
    cameras = {}
    number = r"(-?[0-9.eE+-]+)"

    def matrix(body, key):
        rows = re.findall(r"\[([^\[\]]*)\]", re.search(key + r" = \[(.*)\]", body).group(1))
        return np.array([[float(v) for v in re.findall(number, row)] for row in rows])

    for match in re.finditer(r"\[cam_(\d+)\](.*?)(?=\n\[|\Z)", text, re.S):
        body = match.group(2)
        vector = lambda key: np.array([float(v) for v in re.findall(
            number, re.search(key + r" = \[(.*?)\]", body).group(1))])
        cam_from_world = np.eye(4)
        cam_from_world[:3, :3] = matrix(body, "rotation")
        cam_from_world[:3, 3] = vector("translation")
        error = float(re.search(r"error = ([0-9.]+)", body).group(1))
        cameras[int(match.group(1))] = (matrix(body, "matrix"), vector("distortions"),
                                        cam_from_world, error)
    return cameras


def read_corners(path):
    """image stem -> (ids, pixels Nx2) of the seen points of the images where the board was found."""
    import numpy as np
    rows = {}
    for line in open(path):
        if line.startswith("#") or not line.strip():
            continue
        name, x, y, level = line.split()
        points = rows.setdefault(os.path.splitext(name)[0], [])
        points.append(None if "-" in (x, y, level) else (float(x), float(y)))
    images = {}
    for stem, points in rows.items():
        seen = [(i, p) for i, p in enumerate(points) if p is not None]
        if len(points) == POINT_COLS * POINT_ROWS and len(seen) >= MIN_POINTS:
            images[stem] = (np.array([i for i, _ in seen]),
                            np.array([p for _, p in seen], dtype=np.float64))
    return images


def board_points(ids):
    import numpy as np
    return np.array([[((i % POINT_COLS) + 1) * SQUARE_M, ((i // POINT_COLS) + 1) * SQUARE_M, 0.0]
                     for i in ids], dtype=np.float64)


def transform(rotation, translation):
    import numpy as np
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = np.ravel(translation)
    return out


def rotation_angle_deg(rotation):
    return math.degrees(math.acos(max(-1.0, min(1.0, (rotation.trace() - 1.0) / 2.0))))


def chain(images, cams):
    """The spanning tree from cams[0], the pair sharing most instants first: [(parent, child, n)]."""
    placed, edges = [cams[0]], []
    while len(placed) < len(cams):
        best = max(((len(images[a].keys() & images[b].keys()), -cams.index(a), -cams.index(b), a, b)
                    for a in placed for b in cams if b not in placed), default=None)
        if best is None or best[0] == 0:
            sys.exit("eval_rig_caliscope: error: a camera shares no instant with the others")
        edges.append((best[3], best[4], best[0]))
        placed.append(best[4])
    return edges


def opencv_rig(images, cams, flags):
    """cam -> (K, distortion, rig_from_cam 4x4, calibrateCamera RMS) and the chain's pairs."""
    import cv2
    import numpy as np
    intrinsics = {}
    for c in cams:
        views = list(images[c].values())
        rms, k, d, _, _ = cv2.calibrateCamera(
            [board_points(ids).astype(np.float32) for ids, _ in views],
            [px.astype(np.float32) for _, px in views], SIZE, None, None, flags=flags)
        intrinsics[c] = (k, d, rms)
    rig_from_cam = {cams[0]: np.eye(4)}
    edges = chain(images, cams)
    for a, b, _ in edges:
        objects, pixels_a, pixels_b = [], [], []
        for stem in sorted(images[a].keys() & images[b].keys()):
            (ids_a, px_a), (ids_b, px_b) = images[a][stem], images[b][stem]
            common = np.intersect1d(ids_a, ids_b)
            if len(common) < MIN_POINTS:
                continue
            objects.append(board_points(common).astype(np.float32))
            pixels_a.append(px_a[np.searchsorted(ids_a, common)].astype(np.float32))
            pixels_b.append(px_b[np.searchsorted(ids_b, common)].astype(np.float32))
        ka, da, _ = intrinsics[a]
        kb, db, _ = intrinsics[b]
        _, _, _, _, _, r, t, _, _ = cv2.stereoCalibrate(
            objects, pixels_a, pixels_b, ka, da, kb, db, SIZE, flags=flags | cv2.CALIB_FIX_INTRINSIC)
        rig_from_cam[b] = rig_from_cam[a] @ np.linalg.inv(transform(r, t))  # b_from_a = (r, t)
    return {c: (intrinsics[c][0], intrinsics[c][1], rig_from_cam[c], intrinsics[c][2])
            for c in cams}, edges


def rig_errors(rig, images, stems):
    """Per camera (RMS px, points) of `stems`, each instant posed once over every camera that sees
    it with the rig fixed (rig: cam -> (K, distortion, rig_from_cam)); no robust loss."""
    import cv2
    import numpy as np
    from scipy.optimize import least_squares
    squares = {c: [0.0, 0] for c in rig}
    for stem in stems:
        views = [(c,) + images[c][stem] for c in rig if stem in images[c]]
        if not views:
            continue
        cam_from_rig = {c: np.linalg.inv(rig[c][2]) for c, _, _ in views}

        def residuals(x, views=views, cam_from_rig=cam_from_rig):
            rig_from_board = transform(cv2.Rodrigues(x[:3])[0], x[3:])
            out = []
            for c, ids, px in views:
                pose = cam_from_rig[c] @ rig_from_board
                projected, _ = cv2.projectPoints(board_points(ids), cv2.Rodrigues(pose[:3, :3])[0],
                                                 pose[:3, 3], rig[c][0], rig[c][1])
                out.append((projected.reshape(-1, 2) - px).ravel())
            return np.concatenate(out)

        c0, ids0, px0 = views[0]
        _, rvec, tvec = cv2.solvePnP(board_points(ids0), px0, rig[c0][0], rig[c0][1])
        start = rig[c0][2] @ transform(cv2.Rodrigues(rvec)[0], tvec)
        x = least_squares(residuals, np.concatenate(
            [cv2.Rodrigues(start[:3, :3])[0].ravel(), start[:3, 3]]), method="lm").x
        r, offset = residuals(x).reshape(-1, 2), 0
        for c, ids, _ in views:
            squares[c][0] += float((r[offset:offset + len(ids)] ** 2).sum())
            squares[c][1] += len(ids)
            offset += len(ids)
    return {c: (math.sqrt(s / n) if n else float("nan"), n) for c, (s, n) in squares.items()}


def frame_alignment(k, distortion, rays):
    """The rotation raycal_cam_from_cam (3x3) that best turns the directions of a camera model (K,
    distortion: OpenCV's) into raycal's at raycal's calibrated pixels (rays: N x 9, `u v ox oy oz
    dx dy dz num_points`), by SVD (Kabsch), and the RMS angle left (degrees). raycal's camera frame
    has z along the ray of the image centre (docs/calibration.md, "Camera frame"), OpenCV's along
    the principal point's: the rig rotations are compared in one convention through it."""
    import cv2
    import numpy as np
    normalized = cv2.undistortPoints(rays[:, :2].reshape(-1, 1, 2).astype(np.float64), k,
                                     distortion).reshape(-1, 2)
    theirs = np.hstack([normalized, np.ones((len(normalized), 1))])
    theirs /= np.linalg.norm(theirs, axis=1, keepdims=True)
    ours = rays[:, 5:8] / np.linalg.norm(rays[:, 5:8], axis=1, keepdims=True)
    u, _, vt = np.linalg.svd(ours.T @ theirs)
    rotation = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    cosines = np.clip(np.sum((theirs @ rotation.T) * ours, axis=1), -1.0, 1.0)
    return rotation, math.degrees(math.sqrt(float(np.mean(np.arccos(cosines) ** 2))))


def child_cpu_seconds():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--raycal", default="build/bin/raycal")
    parser.add_argument("--datasets", default="/work/shared/datasets")
    parser.add_argument("--holdout", type=int, default=0,
                        help="instants held out of the calibration and evaluated with the rig fixed")
    args = parser.parse_args()
    root = os.path.join(args.datasets, "caliscope_4cam_charuco")
    videos = os.path.join(root, "calibration", "extrinsic")
    if not os.path.isdir(videos):
        print(f"skipped: the caliscope rig is not at {videos} (see the datasets' README)")
        return 77
    try:
        import cv2
        import numpy as np
        import scipy  # noqa: F401 (least_squares)
    except ImportError as e:
        sys.exit(f"eval_rig_caliscope: error: {e}; run it with Debian's /usr/bin/python3 "
                 "(python3-opencv, python3-scipy)")
    if not os.access(args.raycal, os.X_OK):
        sys.exit(f"eval_rig_caliscope: error: {args.raycal} is not an executable raycal; "
                 "build it (cmake --build build --target raycal) or give --raycal")
    caliscope = caliscope_cameras(os.path.join(root, "config.toml"))

    def run(command, quiet=False):
        result = subprocess.run(command, stderr=subprocess.PIPE if quiet else None, text=True)
        if result.returncode != 0:
            sys.stderr.write(result.stderr or "")
            sys.exit(f"eval_rig_caliscope: error: `{' '.join(command)}` failed (its error above)")

    with tempfile.TemporaryDirectory() as tmp:
        model_path = os.path.join(tmp, "rig.json")
        run([args.raycal, "calibrate", videos, "--frames-to", os.path.join(tmp, "rig"),
             "--board", BOARD, "-o", model_path]
            + (["--holdout", str(args.holdout)] if args.holdout else []))
        seconds = child_cpu_seconds()
        rig = json.load(open(model_path))
        names = [camera["name"] for camera in rig["cameras"]]
        images = {}
        for name in names:
            corners = os.path.join(tmp, name + ".vnl")
            run([args.raycal, "detect", os.path.join(tmp, "rig", name), "--board", BOARD, "-o",
                 corners], quiet=True)
            images[name] = read_corners(corners)
    cams = names
    held = {os.path.splitext(n)[0] for n in rig["statistics"].get("held_out_instants", [])}
    training = {c: {s: v for s, v in images[c].items() if s not in held} for c in cams}
    all_training = sorted(set().union(*(v.keys() for v in training.values())))
    held_stems = sorted(held)

    # Each method's rig: cam -> (K, distortion, rig_from_cam); rig frame cam_0's.
    methods = {}
    ours = {}
    for camera in rig["cameras"]:
        rig_from_cam = transform(np.array(camera["rig_from_camera"]["rotation"]["data"]).reshape(3, 3),
                                 camera["rig_from_camera"]["translation_m"]["data"])
        ours[camera["name"]] = (rig_from_cam, np.array(camera["centre_in_rig_m"]["data"]),
                                camera.get("rig_rms_reprojection_px"),
                                camera["model"]["statistics"].get("rms_reprojection_px"),
                                camera.get("held_out_rms_reprojection_px"),
                                camera.get("held_out_num_points"),
                                np.array(camera["model"]["rays"]["data"]).reshape(-1, 9))
    cv5, edges = opencv_rig(training, cams, 0)
    cv8, _ = opencv_rig(training, cams, cv2.CALIB_RATIONAL_MODEL)
    methods["OpenCV 5-param"] = cv5
    methods["OpenCV rational"] = cv8
    cal_id = {c: int(c.split("_")[1]) for c in cams}
    world_from_cam0 = np.linalg.inv(caliscope[cal_id[cams[0]]][2])
    methods["caliscope"] = {c: (caliscope[cal_id[c]][0], caliscope[cal_id[c]][1],
                                np.linalg.inv(caliscope[cal_id[c]][2] @ world_from_cam0), None)
                            for c in cams}
    centres = {"raycal": {c: ours[c][1] for c in cams}}
    rotations = {"raycal": {c: ours[c][0][:3, :3] for c in cams}}
    alignment_residuals = {}
    for method, cameras in methods.items():
        centres[method] = {c: cameras[c][2][:3, 3] for c in cams}
        # Each camera's frame turned into raycal's convention: rig' = A_0 rig, cam' = A_c cam.
        aligned = {c: frame_alignment(cameras[c][0], cameras[c][1], ours[c][6]) for c in cams}
        alignment_residuals[method] = {c: aligned[c][1] for c in cams}
        rotations[method] = {c: aligned[cams[0]][0] @ cameras[c][2][:3, :3] @ aligned[c][0].T
                             for c in cams}
    order = ["raycal", "OpenCV 5-param", "OpenCV rational", "caliscope"]

    print(f"caliscope rig: {len(cams)} cameras calibrated by raycal in {seconds:.0f} s of CPU "
          f"(decoding, detection, calibration); detections of raycal detect: "
          + ", ".join(f"{c} {len(images[c])} images" for c in cams))
    print("OpenCV's chain of pairs (stereoCalibrate, intrinsics fixed): "
          + ", ".join(f"{a} -> {b} ({n} instants)" for a, b, n in edges) + "\n")
    print("| pair | rotation (deg): " + ", ".join(order) + " | centres (mm): " + ", ".join(order)
          + " |\n|---|---|---|")
    for i, a in enumerate(cams):
        for b in cams[i + 1:]:
            angles = [rotation_angle_deg(rotations[m][a].T @ rotations[m][b]) for m in order]
            dists = [1e3 * float(np.linalg.norm(centres[m][a] - centres[m][b])) for m in order]
            print(f"| {a} - {b} | " + ", ".join(f"{v:.2f}" for v in angles) + " | "
                  + ", ".join(f"{v:.1f}" for v in dists) + " |")
    print("\nCamera frames in raycal's convention (z along the image centre's ray): the rotation "
          "turning each method's camera frame into raycal's, fitted on raycal's calibrated pixels, "
          "leaves an RMS angle (degrees) of " + "; ".join(
              m + " " + ", ".join(f"{alignment_residuals[m][c]:.3f}" for c in cams)
              for m in order[1:]))
    print("\nRotation of each rig against caliscope's (degrees, angle of R_method^T R_caliscope of "
          "each camera in cam_0's frame): "
          + "; ".join(m + " " + ", ".join(f"{rotation_angle_deg(rotations[m][c].T @ rotations['caliscope'][c]):.2f}"
                                           for c in cams[1:]) for m in order[:3]))

    train_errors = {m: rig_errors(cameras, training, all_training) for m, cameras in methods.items()}
    held_errors = {m: rig_errors(cameras, images, held_stems) for m, cameras in methods.items()}
    print("\nReprojection RMS (px) with each rig's shared poses, training instants "
          "(caliscope's rig on the same detections):\n")
    print("| camera | " + " | ".join(order) + " | alone: raycal, OpenCV 5, OpenCV rational, "
          "caliscope's `error` |\n|---|---|---|---|---|---|")
    for c in cams:
        print(f"| {c} | {ours[c][2]:.2f} | " + " | ".join(
            f"{train_errors[m][c][0]:.2f}" for m in order[1:]) + f" | {ours[c][3]:.2f}, "
            f"{cv5[c][3]:.2f}, {cv8[c][3]:.2f}, {caliscope[cal_id[c]][3]:.2f} |")
    if held_stems:
        print(f"\nHeld out: {len(held_stems)} instants ({' '.join(held_stems)}), each posed once "
              "with the rig fixed; RMS px (points):\n")
        print("| camera | " + " | ".join(order) + " |\n|---|---|---|---|---|")
        for c in cams:
            rms, points = ours[c][4], ours[c][5]
            print(f"| {c} | " + (f"{rms:.2f} ({points})" if rms is not None else f"- ({points})")
                  + " | " + " | ".join(f"{held_errors[m][c][0]:.2f} ({held_errors[m][c][1]})"
                                       for m in order[1:]) + " |")
        for reason in rig["statistics"].get("held_out_not_posed", []):
            print("not posed by raycal: " + reason)
    return 0


if __name__ == "__main__":
    sys.exit(main())
