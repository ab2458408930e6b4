"""pose2d speed and accuracy on the 720p sample clip, same process, same run.

Prints, per BlazePose variant: decode-only frames/s (the baseline: the same threaded
OpenCV decoder the pipeline uses), whole-pipeline frames/s (decode, ROI tracking,
ONNX inference, gap filling, smoothing; no frame skipped), their ratio, and agreement
with the authors' OpenPose keypoints (PCK@0.2 of the median torso, mean pixel error
over the 13 shared joints), and the person detector's cost (HOG, run at the start and on
re-location only): time per call and calls per clip. Model loading is outside the timed
region.

    .venv/bin/python benchmarks/bench_pose2d.py [--repeats 5] [--heavy PATH.onnx]
"""

import argparse
import os
import statistics
import time

import cv2

from motion.paths import samples_dir
from pose2d import read_openpose, track_video
from pose2d.blazepose import BlazePose
from pose2d.compare import agreement
from pose2d.people import HogPeopleDetector
from pose2d.video import frames, probe

SAMPLE = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"


def decode_fps() -> float:
    info = probe(SAMPLE)
    start = time.perf_counter()
    count = sum(1 for _ in frames(info))
    return count / (time.perf_counter() - start)


class CountingHog(HogPeopleDetector):
    calls = 0

    def detect(self, bgr):
        CountingHog.calls += 1
        return super().detect(bgr)


def pipeline_fps(model) -> tuple[float, object]:
    start = time.perf_counter()
    tracks = track_video(SAMPLE, model=model, people=CountingHog())
    return len(tracks) / (time.perf_counter() - start), tracks


def detector_ms(repeats: int) -> float:
    capture = cv2.VideoCapture(str(SAMPLE))
    frame = capture.read()[1]
    capture.release()
    detector, times = HogPeopleDetector(), []
    for _ in range(repeats):
        start = time.perf_counter()
        detector.detect(frame)
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--heavy", help="path of a converted blazepose_heavy.onnx, if built")
    args = parser.parse_args()

    variants = {"full": BlazePose("full"), "lite": BlazePose("lite")}
    if args.heavy:
        variants["heavy"] = BlazePose("heavy", model_path=args.heavy)
    reference = read_openpose(samples_dir() / "openpose" / "27")
    print(
        f"clip: {SAMPLE.name}, {probe(SAMPLE).frame_count} frames 720x720, "
        f"median of {args.repeats} runs, {os.cpu_count()} CPUs, "
        f"load average before: {os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'variant':8} {'decode fps':>11} {'pipeline fps':>13} {'ratio':>6} "
        f"{'PCK@0.2':>8} {'mean px':>8}"
    )
    for name, model in variants.items():
        pipeline_fps(model)  # warm-up: first-run allocations
        CountingHog.calls = 0
        decode, pipeline = [], []
        for _ in range(args.repeats):  # interleaved, so load changes hit both alike
            decode.append(decode_fps())
            fps, tracks = pipeline_fps(model)
            pipeline.append(fps)
        d, p = statistics.median(decode), statistics.median(pipeline)
        result = agreement(tracks, reference)
        print(
            f"{name:8} {d:11.1f} {p:13.1f} {p / d:6.2f} {result.pck:8.3f} "
            f"{result.mean_error:8.2f}   (person detector calls per clip: "
            f"{CountingHog.calls / args.repeats:g})"
        )
    print(
        f"person detector (HOG, frame shrunk to {HogPeopleDetector().height} px high): "
        f"{detector_ms(args.repeats):.1f} ms a call, median of {args.repeats}"
    )
    print(f"load average after: {os.getloadavg()[0]:.2f} (other processes share these cores)")


if __name__ == "__main__":
    main()
