"""Worker processes of the studies: how they start, and that they never outlive their job.

A study that runs its pieces in a ``ProcessPoolExecutor`` (``dsclab fit``) gets
its pool from :func:`process_pool`: workers start by ``fork`` on Linux when the
parent runs no other thread (they inherit what it has loaded), else by
``spawn``; each ignores Ctrl-C (the job's own process handles it and shuts the
pool down) and watches its parent, exiting as soon as the parent is gone, so a
killed job leaves no orphan computing on.

Examples
--------
>>> start_method() in ('fork', 'spawn')
True
>>> with process_pool(1) as pool:
...     pool.submit(abs, -3).result()
3
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from ...design.compile import process_alive

__all__ = ["start_method", "process_pool", "watch_parent"]


def start_method() -> str:
    """``fork`` on Linux when this process runs no other thread, else ``spawn``."""
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


def watch_parent(parent: int, interval: float = 0.5) -> None:
    """Exit this process when process ``parent`` is gone (run in a daemon thread)."""
    ppid = os.getppid()
    while True:
        time.sleep(interval)
        if os.getppid() != ppid or not process_alive(parent):
            os._exit(1)


def _init_worker(parent: int, initializer, initargs) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=watch_parent, args=(parent,), daemon=True,
                     name="dsclab-worker-watchdog").start()
    if initializer is not None:
        initializer(*initargs)


def process_pool(workers: int, *, method: str | None = None, initializer=None,
                 initargs: tuple = ()) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes that ignore Ctrl-C and exit with their parent.

    ``method`` is the start method (default :func:`start_method`); ``initializer(*initargs)``
    runs in each worker after that set-up.
    """
    return ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context(method or start_method()),
                               initializer=_init_worker,
                               initargs=(os.getpid(), initializer, initargs))
