"""The flange camera in the plant's cycle: when a frame is exposed, when it
is published, and where it goes.

A frame is exposed at the first plant cycle at or after each multiple of
1/fps (the joint sample of that cycle is the state it shows: its stamp is
the exposure stamp, its seq the frame's `joint_seq`), and handed to the
sinks `latency` after exposure:

- `--lockstep` (`InlineCamera`): rendered in the cycle, on plant time, so
  that a run gives the same frames at the same cycles whatever the load;
  simulated time stands still while it renders.
- real time (`ThreadedCamera`): rendered in a thread of its own with its own
  GL context (MuJoCo releases the GIL while it draws with EGL; OSMesa holds
  it for part of the frame and the 1 kHz loop shows it), published at
  exposure + latency on CLOCK_MONOTONIC, or when done if rendering takes
  longer. An exposure due while the previous frame is still rendering is
  skipped and counted (`frames_skipped`). The thread runs at nice 10, so
  that on a loaded machine rendering yields to the loop.

Sinks are callables taking a `Frame`: the image service publisher
(`servod.ImagePublisher`) and `FramesOut` (PNG files with a JSON line each).
"""

import json
import os
import pathlib
import queue
import threading
import time
import zlib

import numpy as np

import png


#: Nice value of the real-time render thread (and Mesa's threads under it).
RENDER_NICE = 10


class Frame:
    """One exposure: the image and what it is of."""

    __slots__ = ("index", "image", "encoding", "stamp_ns", "sim_time_ns", "joint_seq", "intrinsics", "exact_uv",
                 "c_m_o", "render_ns")

    def __init__(self, index, image, encoding, stamp_ns, sim_time_ns, joint_seq, intrinsics, exact_uv, c_m_o,
                 render_ns):
        self.index, self.image, self.encoding = index, image, encoding
        self.stamp_ns, self.sim_time_ns, self.joint_seq = stamp_ns, sim_time_ns, joint_seq
        self.intrinsics, self.exact_uv, self.c_m_o, self.render_ns = intrinsics, exact_uv, c_m_o, render_ns


def exact_uv(sensor) -> list:
    """The exact projections (u, v, px; integer pixel centres) of a sensor sample's points."""
    return [[float(sensor.points[i].u_px), float(sensor.points[i].v_px)] for i in range(int(sensor.n_points))]


class FramesOut:
    """Writes `frame_NNNNNN.png` and one line of `frames.jsonl` per frame
    (index, seq of the joint sample, stamps, intrinsics, exact corners, CRC-32
    of the pixels), and on close `frames.json`, the sidecar `servod-vision
    --source folder:DIR` reads (intrinsics, each file's exposure stamp and
    joint seq)."""

    def __init__(self, folder):
        self.dir = pathlib.Path(folder)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.index_file = (self.dir / "frames.jsonl").open("w")
        self.sidecar = {"frames": []}

    def __call__(self, f: Frame) -> None:
        name = f"frame_{f.index:06d}.png"
        png.write(self.dir / name, f.image)
        k = f.intrinsics
        self.sidecar.update(px=k.px, py=k.py, u0=k.u0, v0=k.v0)
        self.sidecar["frames"].append({"file": name, "exposure_ns": f.stamp_ns, "joint_seq": f.joint_seq})
        line = {
            "file": name,
            "index": f.index,
            "encoding": f.encoding,
            "exposure_stamp_ns": f.stamp_ns,
            "sim_time_ns": f.sim_time_ns,
            "joint_seq": f.joint_seq,
            "intrinsics": {"px": k.px, "py": k.py, "u0": k.u0, "v0": k.v0, "width": k.width, "height": k.height},
            "pixel_centre": "integer",
            "exact_uv_px": f.exact_uv,
            "c_m_o": f.c_m_o,
            "render_ms": f.render_ns / 1e6,
            "crc32": zlib.crc32(np.ascontiguousarray(f.image).tobytes()),
        }
        self.index_file.write(json.dumps(line) + "\n")
        self.index_file.flush()

    def close(self) -> None:
        self.index_file.close()
        if self.sidecar["frames"]:
            (self.dir / "frames.json").write_text(json.dumps(self.sidecar, indent=1) + "\n")


class ImageSink:
    """Publishes frames on `<namespace>/image` (`servod.image.ImagePublisher`),
    the exposure stamp and joint seq of the sample they show in the header."""

    def __init__(self, namespace: str, k):
        from servod import image

        self.pub = image.ImagePublisher(namespace, node_name="mujoco-camera")
        self.camera = image.intrinsics(k.px, k.py, k.u0, k.v0, k.width, k.height)

    def __call__(self, f: Frame) -> None:
        if self.pub.publish(f.image, f.stamp_ns, self.camera, joint_seq=f.joint_seq) is None:
            raise RuntimeError(f"image refused by the publisher: {self.pub.last_refusal}")


class Schedule:
    """Exposure instants k/fps on a clock (ns); `due(t)` once per instant reached."""

    def __init__(self, period_ns: int, start_ns: int):
        self.period_ns = period_ns
        self.next_ns = start_ns

    def due(self, t_ns: int) -> bool:
        if t_ns < self.next_ns:
            return False
        missed = (t_ns - self.next_ns) // self.period_ns
        self.next_ns += (missed + 1) * self.period_ns
        return True


class CameraStats:
    def __init__(self):
        self.render_ns = []
        self.published = 0
        self.skipped = 0

    def report(self, camera) -> dict:
        ms = np.array(self.render_ns, dtype=float) / 1e6
        out = {
            "gl": camera.backend,
            "resolution": [camera.options.width, camera.options.height],
            "fps": camera.options.fps,
            "latency_s": camera.options.latency_s,
            "noise_std": camera.options.noise_std,
            "encoding": camera.options.encoding,
            "frames_rendered": len(ms),
            "frames_published": self.published,
            "frames_skipped": self.skipped,
        }
        if len(ms):
            out["render_ms"] = {"median": float(np.median(ms)), "p90": float(np.percentile(ms, 90)),
                                "max": float(ms.max())}
        return out


class InlineCamera:
    """Lockstep: exposure, rendering and publication on plant time, in the cycle."""

    def __init__(self, make_renderer, make_sinks, options, backend):
        self.renderer = make_renderer()
        self.sinks = make_sinks()
        self.options, self.backend = options, backend
        self.schedule = Schedule(options.period_ns, 0)
        self.latency_ns = round(options.latency_s * 1e9)
        self.pending = []
        self.index = 0
        self.stats = CameraStats()

    @property
    def intrinsics(self):
        return self.renderer.intrinsics

    def after_publish(self, q, js, sensor, sim_time_ns: int) -> None:
        """Called once per new plant sample (not on lockstep republication)."""
        if self.schedule.due(sim_time_ns):
            self.index += 1
            start = time.perf_counter_ns()
            image = self.renderer.render(q, self.index)
            took = time.perf_counter_ns() - start
            self.stats.render_ns.append(took)
            frame = Frame(self.index, image, self.options.encoding, js.stamp_ns, sim_time_ns, js.seq,
                          self.renderer.intrinsics, exact_uv(sensor), _c_m_o(sensor), took)
            self.pending.append((sim_time_ns + self.latency_ns, frame))
        while self.pending and self.pending[0][0] <= sim_time_ns:
            _, frame = self.pending.pop(0)
            for sink in self.sinks:
                sink(frame)
            self.stats.published += 1

    def close(self) -> None:
        for sink in self.sinks:
            getattr(sink, "close", lambda: None)()
        self.renderer.close()


class ThreadedCamera:
    """Real time: a render thread owning the GL context and the sinks."""

    def __init__(self, make_renderer, make_sinks, options, backend, intrinsics):
        self.options, self.backend, self.intrinsics = options, backend, intrinsics
        self.schedule = None
        self.latency_ns = round(options.latency_s * 1e9)
        self.jobs = queue.Queue(maxsize=1)
        self.stats = CameraStats()
        self.index = 0
        self.error = None
        ready = threading.Event()
        self.thread = threading.Thread(target=self._run, args=(make_renderer, make_sinks, ready), daemon=True,
                                       name="render")
        self.thread.start()
        ready.wait()
        if self.error is not None:
            raise self.error

    def after_publish(self, q, js, sensor, sim_time_ns: int) -> None:
        if self.error is not None:
            raise RuntimeError(f"render thread failed: {self.error}") from self.error
        if self.schedule is None:
            self.schedule = Schedule(self.options.period_ns, js.stamp_ns)
        if not self.schedule.due(js.stamp_ns):
            return
        self.index += 1
        job = (self.index, np.array(q, dtype=float), js.stamp_ns, sim_time_ns, js.seq, exact_uv(sensor),
               _c_m_o(sensor))
        try:
            self.jobs.put_nowait(job)
        except queue.Full:
            self.stats.skipped += 1

    def _run(self, make_renderer, make_sinks, ready) -> None:
        # Below the 1 kHz loop: the nice value of this thread is inherited by
        # the rasteriser threads Mesa starts with the context.
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), RENDER_NICE)
        try:
            renderer, sinks = make_renderer(), make_sinks()
        except Exception as e:  # reported to the constructor's caller
            self.error = e
            ready.set()
            return
        ready.set()
        try:
            while True:
                job = self.jobs.get()
                if job is None:
                    return
                index, q, stamp_ns, sim_ns, seq, uv, c_m_o = job
                start = time.perf_counter_ns()
                image = renderer.render(q, index)
                took = time.perf_counter_ns() - start
                self.stats.render_ns.append(took)
                wait_ns = stamp_ns + self.latency_ns - time.monotonic_ns()
                if wait_ns > 0:
                    time.sleep(wait_ns * 1e-9)
                frame = Frame(index, image, self.options.encoding, stamp_ns, sim_ns, seq, renderer.intrinsics, uv,
                              c_m_o, took)
                for sink in sinks:
                    sink(frame)
                self.stats.published += 1
        except Exception as e:  # handed to the loop by the next after_publish
            self.error = e
        finally:
            for sink in sinks:
                getattr(sink, "close", lambda: None)()
            renderer.close()

    def close(self) -> None:
        self.jobs.put(None)
        self.thread.join(timeout=5.0)


def _c_m_o(sensor) -> list:
    return {"t_m": list(sensor.c_t_o_m), "thetau_rad": list(sensor.c_thetau_o_rad)}
