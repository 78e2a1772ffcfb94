"""The edge kernels' compile, done once per machine and shared by the processes that need it (issue 11).

``app.core.vision.kernels`` compiles with numba on first use and caches the machine code on disk (numba's
``cache=True``: ``NUMBA_CACHE_DIR``, else ``__pycache__`` beside the source). On a machine that never ran them
that compile takes 5-7 s of one core, and every process that starts before the cache is written compiles them
again. So whoever warms them up takes an exclusive lock in the cache folder first: ``serve`` starts
``yarn-margin warm-up`` the moment it knows a worker will run (while the API imports and the worker starts,
on the other core), the worker's own warm-up waits on the lock and then loads what was written, and
``yarn-margin warm-up`` at install time (the Dockerfile, the README's quick start) leaves nothing to compile.

This is the shell around the pure ``kernels.warm_up``: files, a lock, a clock.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from app.core.vision import kernels

log = logging.getLogger("yarn_margin.kernels")

LOCK_PREFIX = "yarn-margin-warm-up"
"""The lock files: ``yarn-margin-warm-up-<stage>.lock`` in the cache folder, one per ``kernels.WARM_UP_STAGES``."""
LOCK_WAIT_S = 180.0
"""How long a warm-up waits for another process's (a compile under load takes 5-30 s). After that it compiles
alongside: slower, never stuck."""


@dataclass(frozen=True)
class WarmUp:
    """What a warm-up did: kernels compiled and loaded from the on-disk cache, its seconds (``waited_s`` of them
    on another process's lock), and where the cache is."""

    compiled: int
    loaded: int
    seconds: float
    waited_s: float
    cache_path: Path | None

    def describe(self) -> str:
        waited = f", {self.waited_s:.1f} s of it waiting for another process's" if self.waited_s >= 0.1 else ""
        return (f"edge kernels: {self.compiled} compiled, {self.loaded} loaded from the cache in {self.seconds:.1f} s"
                f"{waited} (cache {self.cache_path})")


def cache_path() -> Path | None:
    """The folder numba caches the kernels in (``NUMBA_CACHE_DIR``, or ``__pycache__`` beside them), None where
    it has none."""
    path = kernels.row_profiles.stats.cache_path
    return None if path is None else Path(path)


def dispatchers() -> list[object]:
    """The kernels that compile on their own (the helpers inlined into them do not)."""
    return [f for f in vars(kernels).values()
            if hasattr(f, "stats") and getattr(f, "targetoptions", {}).get("inline", "never") == "never"]


def _counts() -> tuple[int, int]:
    compiled = loaded = 0
    for f in dispatchers():
        stats = f.stats  # type: ignore[attr-defined]
        compiled += sum(stats.cache_misses.values())
        loaded += sum(stats.cache_hits.values())
    return compiled, loaded


def _try_lock(handle: IO[bytes]) -> bool:
    import fcntl

    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


@contextlib.contextmanager
def _exclusive(folder: Path | None, stage: str, wait_s: float) -> Iterator[float]:
    """The warm-up lock of ``stage`` in ``folder`` (yields the seconds waited for it). Where it cannot be had (no
    cache folder, none can be made, a file system without locks, ``wait_s`` passed), the warm-up runs without it."""
    started = time.monotonic()
    if folder is None:
        yield 0.0
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle = open(lock_path(folder, stage), "ab")  # noqa: SIM115 (held for the body below)
    except OSError as exc:
        log.warning("edge kernels: no warm-up lock in %s (%s); compiling without it", folder, exc)
        yield 0.0
        return
    with handle:
        try:
            locked = _try_lock(handle)
            while not locked and time.monotonic() - started < wait_s:
                time.sleep(0.1)
                locked = _try_lock(handle)
        except (ImportError, OSError) as exc:  # no fcntl (not POSIX), or locks unsupported here
            log.warning("edge kernels: cannot lock %s (%s); compiling without it", lock_path(folder, stage), exc)
            locked = False
        if not locked and time.monotonic() - started >= wait_s:
            log.warning("edge kernels: another process held the warm-up lock for %.0f s; compiling alongside it",
                        wait_s)
        yield time.monotonic() - started  # the lock is released when the handle closes


def lock_path(folder: Path, stage: str) -> Path:
    return folder / f"{LOCK_PREFIX}-{stage}.lock"


def warm_up(wait_s: float = LOCK_WAIT_S, edges_ready: Callable[[], None] | None = None) -> WarmUp:
    """Compile (or load) every kernel with the argument types the measurement passes, stage by stage, each under
    its lock. ``edges_ready`` is called once the kernels every measurement needs are in: the worker measures from
    then on, while the side-pair localiser's still compile."""
    started = time.monotonic()
    folder = cache_path()
    waited = 0.0
    for stage, compile_stage in kernels.WARM_UP_STAGES.items():
        with _exclusive(folder, stage, wait_s) as waited_s:
            compile_stage()
        waited += waited_s
        if stage == "edges" and edges_ready is not None:
            edges_ready()
    compiled, loaded = _counts()
    return WarmUp(compiled=compiled, loaded=loaded, seconds=time.monotonic() - started, waited_s=waited,
                  cache_path=folder)


def cached() -> bool:
    """Whether every kernel has an entry in the on-disk cache for its source as it is now (numba's own index,
    read as numba reads it). Anything unexpected counts as not cached: the price is a warm-up that only loads."""
    try:
        return all(bool(f._cache._cache_file._load_index()) for f in dispatchers())  # type: ignore[attr-defined]
    except Exception:  # a numba without these internals, an unreadable index: warm up to be sure
        return False


def writable(folder: Path | None) -> bool:
    """Whether numba can write its cache to ``folder`` (else every process compiles the kernels again)."""
    if folder is None:
        return False
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK | os.X_OK)


def main() -> int:
    """``python -m app.kernel_cache``: the warm-up ``serve`` starts beside itself (numpy and numba only: a lighter
    start than the ``yarn-margin warm-up`` command's). One line on standard output, or the error on standard error."""
    try:
        print(warm_up().describe(), flush=True)
    except Exception as exc:  # reported; the worker then compiles for itself
        print(f"edge kernels: warm-up failed ({type(exc).__name__}: {exc}); the worker compiles them itself",
              file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
