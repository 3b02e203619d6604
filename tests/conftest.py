import pytest
import torch

ONE_THREAD_DIRS = ("deploy", "distill")  # small models whose tests thrash with 2 intra-op threads


@pytest.fixture(autouse=True)
def one_torch_thread(request):
    """Small models on a shared 2-core machine: 2 intra-op threads thrash (measured 12x slower)."""
    if request.path.parent.name not in ONE_THREAD_DIRS:
        yield
        return
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


# the real pen scene, hold references and a tracking-env factory (tests/envs, tests/eval)
from env_fixtures import hold_refs, home_state, make_env, pen_scene  # noqa: E402,F401
