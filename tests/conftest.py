"""Fixtures shared by the Drake-side tests, and the CI rule: under ``CI`` a skip is a failure."""

import os

import numpy as np
import pytest
import torch

pytest_plugins = ["pytester"]  # tests/test_ci_skips.py runs pytest on files of its own


def _under_ci() -> bool:
    """``CI`` set to anything but empty, 0, false or no (CI services set CI=true; so does .ci/run)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def _as_ci_failure(report: pytest.TestReport | pytest.CollectReport) -> None:
    """Turn a skipped report into a failed one that says what was skipped: a tool the tests need
    (diffusers, Graphviz's dot, Chromium) missing on CI must fail the run, not pass it unseen."""
    if not (_under_ci() and report.skipped) or hasattr(report, "wasxfail"):
        return
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = "failed"
    report.longrepr = (f"skipped under CI={os.environ['CI']}: {reason}\n"
                       "CI must provide what the tests need (bash scripts/install.sh --test)")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    outcome = yield
    _as_ci_failure(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector):
    outcome = yield  # a module that skips itself (pytest.importorskip at import)
    _as_ci_failure(outcome.get_result())


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory):
    """A random tiny `sdp` checkpoint whose actions stay in reach over the blocks."""
    from sdp_drake.policy.checkpoint import save_policy
    from sdp_drake.policy.config import make_config
    from sdp_drake.policy.data import Normalizer
    from sdp_drake.policy.model import SdpModel

    def norm(lo, hi):
        lo, hi = np.asarray(lo, np.float32), np.asarray(hi, np.float32)
        return Normalizer((hi + lo) / 2, (hi - lo) / 2, "minmax", lo, hi)

    torch.manual_seed(0)
    model = SdpModel(make_config("tiny", "sdp", chunk_size=10), 8, {
        # actions in a small box over the blocks, so that the arm moves but stays reachable
        "actions": norm([0.38, -0.1, 0.12, -0.2, -0.2, -0.4, 0.0], [0.52, 0.1, 0.28, 0.2, 0.2, 0.4, 0.08]),
        "proprio": norm([-3.2] * 6 + [0.0, 0.0], [3.2] * 6 + [0.045, 0.045]),
    }).eval()
    with torch.no_grad():  # zero-initialised layers (AdaLN, skill FFN) would hide the skill's effect
        for p in model.parameters():
            if p.requires_grad and not p.abs().any():
                p.normal_(0.0, 0.3)
    return save_policy(model, tmp_path_factory.mktemp("ckpt") / "tiny.safetensors")
