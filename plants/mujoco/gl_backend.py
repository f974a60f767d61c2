"""Which OpenGL the MuJoCo renderer gets, chosen before `mujoco` is imported
(MuJoCo reads `MUJOCO_GL` and PyOpenGL `PYOPENGL_PLATFORM` at import time,
and a context fails without the latter).

- `egl`: Mesa's EGL (Debian `libegl1 libgl1-mesa-dri`), headless, the
  renderer may run in a thread (MuJoCo releases the GIL while it draws).
- `osmesa`: Mesa's off-screen rasteriser (Debian `libosmesa6`), the
  fallback where EGL cannot make a context.
- `auto`: EGL when a context can be made, else OSMesa; each is tried in a
  short-lived child interpreter, since a failed platform cannot be unloaded.

`.ci/install-system-deps` installs both.
"""

import os
import subprocess
import sys

BACKENDS = ("egl", "osmesa")
PROBE = "import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()"


def environment(name: str) -> dict:
    return {"MUJOCO_GL": name, "PYOPENGL_PLATFORM": name}


def probe(name: str) -> str | None:
    """None when `name` makes a GL context here, else why not (its stderr)."""
    env = dict(os.environ, **environment(name))
    try:
        out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "timed out"
    if out.returncode == 0:
        return None
    # The first exception's message (MuJoCo's `__del__` adds a second one).
    lines = [t for t in out.stderr.splitlines() if t and not t[0].isspace()]
    lines = [t for t in lines if not t.startswith(("Traceback", "Exception ignored"))]
    return lines[0] if lines else f"exit status {out.returncode}"


def select(requested: str) -> str:
    """Sets the environment for `requested` (`auto`, `egl`, `osmesa`) and
    returns the backend chosen; SystemExit when none works."""
    if "mujoco" in sys.modules:
        raise RuntimeError("gl_backend.select must run before mujoco is imported")
    if requested not in ("auto",) + BACKENDS:
        raise SystemExit(f"--gl {requested}: use auto, egl or osmesa")
    candidates = BACKENDS if requested == "auto" else (requested,)
    failures = []
    for name in candidates:
        why = probe(name)
        if why is None:
            os.environ.update(environment(name))
            if failures:
                print(f"mujoco-plant: {'; '.join(failures)}: rendering with {name}", file=sys.stderr)
            return name
        failures.append(f"{name}: {why}")
    raise SystemExit(
        "mujoco-plant: no OpenGL context for rendering ("
        + "; ".join(failures)
        + "). Install Mesa's EGL/OSMesa: .ci/install-system-deps"
    )
