"""Fixtures shared by the test modules."""

import os

import pytest
import torch as th

# Under pytest-xdist each worker gets its share of the cores: threads beyond them spin against each other's
# (one test ran 10x slower with 2 workers of 2 threads on 2 cores). Subprocesses the tests start inherit it.
WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if WORKERS > 1:
    os.environ["OMP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // WORKERS))
    th.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))
TORCH_THREADS = th.get_num_threads()


@pytest.fixture
def one_torch_thread():
    """Tiny models: a second thread only adds synchronisation, which a busy 2-core machine turns into seconds an
    update. Modules of tiny models use it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    n = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(n)
