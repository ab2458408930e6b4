"""pose2d speed and accuracy on the 720p sample clip, same process, same run.

Prints, per BlazePose variant and onnxruntime thread count: decode-only frames/s (the
baseline: the same threaded OpenCV decoder the pipeline uses), whole-pipeline frames/s
(decode, ROI tracking, ONNX inference, gap filling, smoothing; the model on every frame, or
on every k-th tracked frame with --keyframe-every), their
ratio, the CPU time per frame of both (process CPU time, all threads) and its ratio
(less sensitive to other processes on the machine than wall time), and agreement
with the authors' OpenPose keypoints (PCK@0.2 of the median torso, mean pixel error
over the 13 shared joints), and the person detector's cost (HOG, run at the start and on
re-location only): time per call and calls per clip. Model loading is outside the timed
region.

    .venv/bin/python benchmarks/bench_pose2d.py [--repeats 5] [--threads 1 2] [--heavy PATH.onnx]
        [--candidates] [--keyframe-every 1 2 3]

--candidates also measures the speed-ups that were tried and not kept: several crops per
onnxruntime call (a batch-dimension copy of each model, made in a temporary folder; needs
the `onnx` package) and decoding on the tracking thread instead of its own thread.
"""

import argparse
import os
import statistics
import time
from pathlib import Path

import cv2

from motion.paths import samples_dir
from pose2d import read_openpose, track_video
from pose2d.blazepose import MODELS_DIR, BlazePose
from pose2d.compare import agreement
from pose2d.people import HogPeopleDetector
from pose2d.tracking import RoiTracker
from pose2d.video import frames, probe

SAMPLE = samples_dir() / "video" / "27_Tennage_Hooligan.mp4"


def decode_fps() -> tuple[float, float]:
    """Frames/s and CPU ms a frame of decoding alone."""
    info = probe(SAMPLE)
    start, cpu = time.perf_counter(), time.process_time()
    count = sum(1 for _ in frames(info))
    return count / (time.perf_counter() - start), 1000 * (time.process_time() - cpu) / count


class CountingHog(HogPeopleDetector):
    calls = 0

    def detect(self, bgr):
        CountingHog.calls += 1
        return super().detect(bgr)


def pipeline_fps(model, keyframe_every: int = 1) -> tuple[float, float, object]:
    """Frames/s, CPU ms a frame, and the tracks of the whole pipeline."""
    start, cpu = time.perf_counter(), time.process_time()
    tracks = track_video(SAMPLE, model=model, people=CountingHog(), keyframe_every=keyframe_every)
    wall, used = time.perf_counter() - start, time.process_time() - cpu
    return len(tracks) / wall, 1000 * used / len(tracks), tracks


def serial_decode_fps(model) -> float:
    """Candidate: decode on the tracking thread (no decode thread), frames/s."""
    capture = cv2.VideoCapture(str(SAMPLE), cv2.CAP_FFMPEG)
    start, tracker, count = time.perf_counter(), None, 0
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        if tracker is None:
            tracker = RoiTracker(model, frame.shape[1], frame.shape[0], people=CountingHog())
        tracker.step(frame)
        count += 1
    capture.release()
    return count / (time.perf_counter() - start)


def batch_ms(path: Path, threads: int, sizes=(1, 2, 4, 8), frames_count: int = 32) -> dict:
    """Candidate: several crops per onnxruntime call; CPU ms a crop for each batch size."""
    import tempfile

    import numpy as np
    import onnx
    from onnx import numpy_helper

    from motion.onnx_session import open_session

    graph = onnx.load(str(path))
    del graph.graph.value_info[:]  # inferred shapes: batch 1
    for value in [*graph.graph.input, *graph.graph.output]:
        value.type.tensor_type.shape.dim[0].dim_param = "batch"
    constants = {init.name: init for init in graph.graph.initializer}
    for node in graph.graph.node:  # the two output Reshapes to (1, n): make them (-1, n)
        if node.op_type == "Reshape" and node.input[1] in constants:
            shape = numpy_helper.to_array(constants[node.input[1]]).copy()
            shape[0] = -1
            constants[node.input[1]].CopyFrom(numpy_helper.from_array(shape, node.input[1]))
    rng = np.random.default_rng(0)
    crops = rng.random((frames_count, 256, 256, 3), dtype=np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        batched = Path(tmp) / "batched.onnx"
        onnx.save(graph, str(batched))
        session = open_session(batched, threads)
        result = {}
        for size in sizes:
            session.run(None, {"input_1": crops[:size]})
            cpu = time.process_time()
            for start in range(0, frames_count, size):
                session.run(None, {"input_1": crops[start : start + size]})
            result[size] = 1000 * (time.process_time() - cpu) / frames_count
    return result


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
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--heavy", help="path of a converted blazepose_heavy.onnx, if built")
    parser.add_argument("--candidates", action="store_true", help="also the rejected ones")
    parser.add_argument(
        "--keyframe-every",
        type=int,
        nargs="+",
        default=[1, 2],
        help="run the keypoint model on every k-th tracked frame (track_video keyframe_every)",
    )
    args = parser.parse_args()

    paths = {name: MODELS_DIR / f"blazepose_{name}.onnx" for name in ("full_int8", "full", "lite")}
    if args.heavy:
        paths["heavy"] = Path(args.heavy)
    variants = {
        (name, threads): BlazePose(name, threads=threads, model_path=path)
        for name, path in paths.items()
        for threads in args.threads
    }
    reference = read_openpose(samples_dir() / "openpose" / "27")
    print(
        f"clip: {SAMPLE.name}, {probe(SAMPLE).frame_count} frames 720x720, "
        f"median of {args.repeats} runs, {os.cpu_count()} CPUs, "
        f"load average before: {os.getloadavg()[0]:.2f}"
    )
    for model in variants.values():
        pipeline_fps(model)  # warm-up: first-run allocations
    # Interleaved rounds, each with its own decode-only baseline, so load changes hit all alike.
    decode: list[tuple[float, float]] = []
    runs: dict = {(*key, k): [] for key in variants for k in args.keyframe_every}
    CountingHog.calls = 0
    for _ in range(args.repeats):
        decode.append(decode_fps())
        for name, threads, k in runs:
            runs[(name, threads, k)].append(pipeline_fps(variants[(name, threads)], k))
    d_fps = statistics.median(fps for fps, _ in decode)
    d_cpu = statistics.median(cpu for _, cpu in decode)
    print(f"decode only: {d_fps:.1f} fps, {d_cpu:.2f} ms CPU a frame")
    print(
        f"{'variant':10} {'threads':>7} {'every':>5} {'fps':>7} {'ratio':>6} {'CPU ms':>7} "
        f"{'CPU ratio':>9} {'PCK@0.2':>8} {'mean px':>8}"
    )
    for (name, threads, k), results in runs.items():
        fps = statistics.median(r[0] for r in results)
        cpu = statistics.median(r[1] for r in results)
        result = agreement(results[-1][2], reference)
        print(
            f"{name:10} {threads:7d} {k:5d} {fps:7.1f} {fps / d_fps:6.3f} {cpu:7.2f} "
            f"{d_cpu / cpu:9.3f} {result.pck:8.3f} {result.mean_error:8.2f}"
        )
    print(
        f"person detector calls per clip: {CountingHog.calls / (args.repeats * len(runs)):g}; "
        f"HOG (frame shrunk to {HogPeopleDetector().height} px high): "
        f"{detector_ms(args.repeats):.1f} ms a call, median of {args.repeats}"
    )
    if args.candidates:
        for name in ("full_int8", "full"):
            for threads in args.threads:
                per_crop = batch_ms(paths[name], threads)
                listed = ", ".join(f"{size}: {ms:.2f}" for size, ms in per_crop.items())
                print(f"{name} {threads} threads, CPU ms a crop by batch size: {listed}")
            model = variants[(name, args.threads[0])]
            serial = statistics.median(serial_decode_fps(model) for _ in range(args.repeats))
            threaded = statistics.median(pipeline_fps(model)[0] for _ in range(args.repeats))
            print(
                f"{name} {args.threads[0]} threads: decode on the tracking thread "
                f"{serial:.1f} fps, on its own thread {threaded:.1f} fps"
            )
    print(f"load average after: {os.getloadavg()[0]:.2f} (other processes share these cores)")


if __name__ == "__main__":
    main()
