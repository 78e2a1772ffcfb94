"""``yarn-margin warm-up`` and its lock (app/kernel_cache.py), as real processes on a new numba cache folder.

What a first start of a new install depends on (issue 11): the kernels compile once, into the on-disk cache, and
a second process that wants them while they compile waits for that and loads them instead of compiling again.
"""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from app import kernel_cache


def _warm_up(cache: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    return subprocess.Popen([sys.executable, "-m", "app.cli", "warm-up", "--json"], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _held(lock: Path) -> bool:
    if not lock.exists():
        return False
    with open(lock, "ab") as handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(handle.fileno(), fcntl.LOCK_UN)
        return False


def test_a_second_warm_up_waits_for_the_first_and_loads_what_it_compiled(tmp_path: Path) -> None:
    first = _warm_up(tmp_path)
    deadline = time.monotonic() + 120
    locks: list[Path] = []
    while not locks and time.monotonic() < deadline and first.poll() is None:
        locks = [p for p in tmp_path.glob(f"*/{kernel_cache.LOCK_PREFIX}-edges.lock") if _held(p)]
        time.sleep(0.02)
    assert locks, f"the first warm-up never held its lock: {first.communicate(timeout=120)}"
    second = _warm_up(tmp_path)
    out_first, err_first = first.communicate(timeout=300)
    out_second, err_second = second.communicate(timeout=300)
    assert first.returncode == 0 and second.returncode == 0, (err_first, err_second)
    compiled, waited = json.loads(out_first), json.loads(out_second)
    dispatchers = len(kernel_cache.dispatchers())
    assert compiled["compiled"] == dispatchers and compiled["loaded"] == 0, compiled
    assert waited["compiled"] == 0 and waited["loaded"] == dispatchers, waited
    assert waited["waited_s"] > 0.0
    assert Path(compiled["cache_path"]).parent == tmp_path

    # Told in words, as a person runs it at install time: nothing left to compile.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-m", "app.cli", "warm-up"], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"edge kernels: 0 compiled, {dispatchers} loaded from the cache"), proc.stdout
    assert compiled["cache_path"] in proc.stdout
