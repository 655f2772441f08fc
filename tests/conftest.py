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


@pytest.fixture(autouse=True)
def undecided_run_settings():
    """Each test starts and ends with no decided run settings (``modes.decide``): a test's
    ``notebook_setup`` or command line never fixes the mode of the next test in the worker."""
    from iida_lite.modes import forget_decision

    forget_decision()
    yield
    forget_decision()


@pytest.fixture
def toy_data(monkeypatch):
    """Replace ``build_datasets`` by toy splits (``s' = s + k a``); returns the list of
    seeds whose datasets were built."""
    import iida_lite.experiments.latent_study as latent_study_mod
    import iida_lite.robot.dataset as task_data_mod
    from tests.test_experiment import toy_split

    calls = []

    def fake_build(cfg, progress=True, cache=True, nthread=None):
        calls.append(cfg.seed)
        return {"train": toy_split(30, 12, cfg.seed, "train"),
                "val": toy_split(6, 12, cfg.seed + 10, "val"),
                "test": toy_split(6, 12, cfg.seed + 20, "test")}

    for module in (task_data_mod, latent_study_mod):  # where task_datasets and the latent
        # study's wide test set look the builder up
        monkeypatch.setattr(module, "build_datasets", fake_build)
    return calls
