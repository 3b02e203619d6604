import pytest
import torch


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Small models on a shared 2-core machine: 2 intra-op threads thrash (measured 12x slower)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
