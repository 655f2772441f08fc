"""Fixtures shared by the unit tests."""

import pytest
import torch


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    """The course's networks are small: one intra-op thread is as fast as two, and immune to the
    order-of-magnitude slowdown of oversubscribed cores (pytest -n 2 on 2 cores). Restored at the
    end of the session."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
