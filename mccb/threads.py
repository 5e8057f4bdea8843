"""Keep numerical libraries to one thread (BLAS/LAPACK, OpenMP) inside mccb's hot paths.

numpy's and scipy's OpenBLAS pools and libgomp each start a thread per core.
On a machine shared with other processes (or a process pool with one worker
per core) these threads oversubscribe the cores: ``MCCB.fit`` ran 1.6-2.7x
slower beside two busy processes, and a batch of reproductions 30x slower,
than with one thread. :func:`single_threaded` limits every pool to one thread
for the duration of a block and restores the previous limits afterwards;
:class:`mccb.MCCB` uses it in ``fit``, ``reproduce`` with bounds and
``reproduce_batch``, so timings and results do not depend on the load.

The controller (threadpoolctl's inspection of the loaded libraries, about 2 ms)
is built at the first use and built again only when modules were imported since,
so entering the block costs a few microseconds. :mod:`mccb.parallel` pins its
tasks and every ``mccb`` command with this same block.
"""

from __future__ import annotations

import contextlib
import sys
from typing import Iterator

__all__ = ["single_threaded"]

_controller = None
_modules_seen = -1  # len(sys.modules) when the controller was built


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Run the block with every BLAS and OpenMP pool limited to one thread."""
    global _controller, _modules_seen
    from threadpoolctl import ThreadpoolController

    if _controller is None or len(sys.modules) != _modules_seen:  # a new import may have loaded a BLAS
        _controller = ThreadpoolController()
        _modules_seen = len(sys.modules)
    libs = _controller.lib_controllers
    previous = [lib.num_threads for lib in libs]
    for lib in libs:
        lib.set_num_threads(1)
    try:
        yield
    finally:
        for lib, n in zip(libs, previous):
            lib.set_num_threads(n)
