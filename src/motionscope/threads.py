"""How many threads a run may ask for (``--threads``, the recogniser's ``--set threads``).

OpenCV and onnxruntime start every thread asked for: ``--threads 100000`` made OpenCV start 12 000
of them, took 16 GB and never finished a 20-frame clip. Threads beyond the cores only wait their
turn, so more than :data:`THREADS_PER_CORE` per core is refused.
"""

from __future__ import annotations

import os

#: Threads per core above which a thread count is refused.
THREADS_PER_CORE = 4


def max_threads() -> int:
    """The most threads accepted on this machine (:data:`THREADS_PER_CORE` per core)."""
    return THREADS_PER_CORE * (os.cpu_count() or 1)
