"""An independent check of rendered frames: the AprilTag 3 C library (through
`pupil-apriltags`, pinned in requirements-test.txt) detects the tag in every
frame of a `--frames-out` folder, and its corners are compared with the
plant's exact projections written beside them (frames.jsonl).

AprilTag puts the centre of pixel (0, 0) at (0.5, 0.5); the plant's
projections put it at (0, 0) (scene.Intrinsics): 0.5 is subtracted from the
detector's corners. Its corner order (counter-clockwise on screen from the
tag's bottom-left) is the target's points 3, 2, 1, 0.

    python plants/mujoco/detect_frames.py DIR        # prints one JSON report

The report: frames, detected (id 0 of tag36h11, decision margin > 0), the
corner error (detected − exact, px: RMS, max, mean u and v offsets), the
per-frame mean grey level and black/white contrast, and detector ms/frame.
"""

import json
import pathlib
import sys
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import png  # noqa: E402
import tag36h11  # noqa: E402

#: Detector corner i is target point DETECTOR_TO_TARGET[i].
DETECTOR_TO_TARGET = (3, 2, 1, 0)
#: AprilTag's pixel-centre offset from the plant's convention.
HALF_PIXEL = 0.5


def grey(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return image
    w = image.astype(np.uint16)
    return ((77 * w[..., 0] + 150 * w[..., 1] + 29 * w[..., 2] + 128) >> 8).astype(np.uint8)


def main(folder: str) -> None:
    from pupil_apriltags import Detector

    det = Detector(families="tag36h11", nthreads=1, quad_decimate=1.0, refine_edges=True)
    root = pathlib.Path(folder)
    lines = [json.loads(t) for t in (root / "frames.jsonl").read_text().splitlines() if t.strip()]
    errors, frames, ms, brightness, contrast, missing = [], [], [], [], [], []
    for line in lines:
        img = grey(png.read(root / line["file"]))
        brightness.append(float(img.mean()))
        lo, hi = np.percentile(img, [5, 95])
        contrast.append(float(hi - lo))
        start = time.perf_counter()
        found = [d for d in det.detect(img) if d.tag_id == tag36h11.TAG_ID and d.decision_margin > 0]
        ms.append((time.perf_counter() - start) * 1e3)
        exact = np.array(line["exact_uv_px"], dtype=float)
        if len(found) != 1 or len(exact) != 4:
            missing.append(line["index"])
            continue
        corners = np.asarray(found[0].corners, dtype=float) - HALF_PIXEL
        e = corners - exact[list(DETECTOR_TO_TARGET)]
        errors.append(e)
        frames.append({"index": line["index"], "max_px": float(np.abs(e).max())})
    out = {"frames": len(lines), "detected": len(errors), "missing": missing}
    if errors:
        e = np.concatenate(errors)
        norms = np.linalg.norm(e, axis=1)
        out["corner_error_px"] = {
            "rms": float(np.sqrt(np.mean(norms**2))),
            "max": float(norms.max()),
            "mean_u": float(e[:, 0].mean()),
            "mean_v": float(e[:, 1].mean()),
        }
        out["worst_frame"] = max(frames, key=lambda f: f["max_px"])
    out["mean_grey"] = {"min": min(brightness, default=0.0), "max": max(brightness, default=0.0)}
    out["contrast_p5_p95"] = {"min": min(contrast, default=0.0)}
    out["detector_ms"] = {"median": float(np.median(ms)) if ms else None}
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
