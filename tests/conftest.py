"""Fixtures shared by the test modules."""

import pytest
import torch as th


@pytest.fixture
def one_torch_thread():
    """Tiny models: a second thread only adds synchronisation, which a busy 2-core machine turns into seconds an
    update. Modules of tiny models use it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    n = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(n)
