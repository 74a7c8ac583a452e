"""`s2l-track`: track the markers of a recorded video offline into a bag of MarkerFrames.

The paper tracked its 30 Hz camera video offline; this does the same with the live tracker's
code (s2l_drivers.tracker), writing /s2l/camera/markers into a rosbag2 MCAP bag that s2l-train
reads like a live recording. Stamps are `--start-time` + frame_index / fps.

    s2l-track ringdown.mp4 --out data/ringdown_markers [--fps 30] [--start-time 1765700000.0]
"""
from __future__ import annotations

import argparse
import sys
import time

import cv2
import numpy as np

from s2l_common.bags import BagWriter, header, make_msg

from .tracker import DetectorConfig, MarkerTracker, detect_markers, open_video


def _triple(text: str) -> tuple:
    parts = [int(v) for v in text.split(",")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError("expected H,S,V (three integers)")
    return tuple(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="s2l-track", description=__doc__.split("\n\n")[0])
    ap.add_argument("video", help="video file (anything OpenCV reads)")
    ap.add_argument("--out", required=True, help="output bag folder (must not exist)")
    ap.add_argument("--fps", type=float, default=0.0, help="frame rate (default: from the file, else 30)")
    ap.add_argument("--start-time", type=float, default=None,
                    help="stamp of frame 0 [s since the epoch] (default: the file's modification time)")
    ap.add_argument("--markers", type=int, default=19, help="number of markers (default 19)")
    ap.add_argument("--hsv-lo", type=_triple, default=DetectorConfig.hsv_lo, help="H,S,V lower bound")
    ap.add_argument("--hsv-hi", type=_triple, default=DetectorConfig.hsv_hi, help="H,S,V upper bound")
    ap.add_argument("--min-area", type=int, default=DetectorConfig.min_area)
    ap.add_argument("--max-area", type=int, default=DetectorConfig.max_area)
    ap.add_argument("--max-jump", type=float, default=25.0, help="largest frame-to-frame motion [px]")
    args = ap.parse_args(argv)

    config = DetectorConfig(args.hsv_lo, args.hsv_hi, args.min_area, args.max_area)
    try:
        config.validate()
        cap = open_video(args.video)
    except (OSError, ValueError) as exc:
        print(f"s2l-track: {exc}", file=sys.stderr)
        return 2
    fps = args.fps or cap.get(cv2.CAP_PROP_FPS) or 30.0
    if args.start_time is None:
        import os
        args.start_time = os.path.getmtime(args.video)
    total = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None
    tracker = MarkerTracker(args.markers, args.max_jump)
    t0_ns = int(round(args.start_time * 1e9))
    frames = invisible = 0
    started = time.monotonic()
    try:
        writer = BagWriter(args.out)
    except Exception as exc:  # e.g. the folder exists
        print(f"s2l-track: cannot create bag {args.out}: {exc}", file=sys.stderr)
        return 2
    with writer:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            xy, visible = tracker.update(detect_markers(frame, config))
            stamp = t0_ns + int(round(frames * 1e9 / fps))
            msg = make_msg("s2l_msgs/msg/MarkerFrame", header=header(stamp, "camera_optical"),
                           frame_index=frames, marker_ids=tracker.ids,
                           xy=xy.ravel().astype(np.float32), visible=visible.astype(bool))
            writer.write("/s2l/camera/markers", msg, stamp)
            frames += 1
            invisible += int((~visible).sum())
            if frames % 300 == 0:
                print(f"s2l-track: {frames}/{total or '?'} frames", file=sys.stderr, flush=True)
    cap.release()
    if frames == 0:
        print(f"s2l-track: {args.video} has no readable frames", file=sys.stderr)
        return 1
    seen = 1 - invisible / (frames * args.markers)
    print(f"s2l-track: {frames} frames at {fps:g} Hz -> {args.out} "
          f"({seen:.1%} of marker positions visible, {time.monotonic() - started:.1f} s)")
    if not tracker.initialised:
        print("s2l-track: warning: no frame showed all markers, so no ids were assigned; "
              "check --markers and the colour range (--hsv-lo/--hsv-hi)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
