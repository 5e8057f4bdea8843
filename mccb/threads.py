"""Keep numerical libraries to one thread (BLAS/LAPACK, OpenMP) inside mccb's hot paths.

numpy's and scipy's OpenBLAS pools and libgomp each start a thread per core.
On a machine shared with other processes (or a process pool with one worker
per core) these threads oversubscribe the cores: ``MCCB.fit`` ran 1.6-2.7x
slower beside two busy processes, and a batch of reproductions 30x slower,
than with one thread. :func:`single_threaded` limits every pool to one thread
for the duration of a block and restores the previous limits afterwards;
:class:`mccb.MCCB` uses it in ``fit``, ``reproduce`` with bounds and
``reproduce_batch``, so timings and results do not depend on the load.

The controller is built once, at the first use (it inspects the libraries
loaded by then: numpy's, scipy's and scikit-learn's, which mccb imports), so
entering the block costs a few microseconds.
"""

from __future__ import annotations

import contextlib
from typing import Iterator

__all__ = ["single_threaded"]

_controller = None


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """Run the block with every BLAS and OpenMP pool limited to one thread."""
    global _controller
    from threadpoolctl import ThreadpoolController

    if _controller is None:
        _controller = ThreadpoolController()
    libs = _controller.lib_controllers
    previous = [lib.num_threads for lib in libs]
    for lib in libs:
        lib.set_num_threads(1)
    try:
        yield
    finally:
        for lib, n in zip(libs, previous):
            lib.set_num_threads(n)
