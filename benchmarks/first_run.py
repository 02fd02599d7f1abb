"""The first run's compile of the numba kernels, in a fresh process with an empty cache.

Compiles (``NUMBA_CACHE_DIR`` = a new temporary folder) what a first ``peelshape run`` of a
study without gradients compiles (the peel: ``warm_kernels(sensitivities=False)``), then the
sensitivity kernels (gradient methods), and prints the seconds and the ten kernels that took
longest to compile on their own (numba's compile events; a kernel's callees excluded).
Run it on an otherwise idle core, e.g. ``taskset -c 1 python benchmarks/first_run.py``.

    python benchmarks/first_run.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

_CHILD = r"""
import time
from collections import defaultdict
from numba.core import event
t0 = time.perf_counter()
from peelshape.simulate import warm_kernels
t1 = time.perf_counter()
with event.install_recorder("numba:compile") as rec:
    peel = warm_kernels(sensitivities=False)
t2 = time.perf_counter()
sens = warm_kernels(sensitivities=True)
print(f"import {t1 - t0:.1f} s; peel kernels compiled in {peel:.1f} s; the sensitivity "
      f"kernels in {sens:.1f} s more")
stack, own, count = [], defaultdict(float), defaultdict(int)
for ts, ev in rec.buffer:
    name = ev.data["dispatcher"].py_func.__qualname__
    if ev.is_start:
        stack.append([name, ts, 0.0])
    else:
        n, t, child = stack.pop()
        own[n] += ts - t - child
        count[n] += 1
        if stack:
            stack[-1][2] += ts - t
print("longest own compile times (s, specialisations):")
for n, s in sorted(own.items(), key=lambda kv: -kv[1])[:10]:
    print(f"  {s:6.1f} {count[n]:3d}  {n}")
"""


def main():
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        subprocess.run([sys.executable, "-c", _CHILD], env=env, check=True)


if __name__ == "__main__":
    main()
