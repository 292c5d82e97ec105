"""`fdc_jax.studies.gradient_check.slopes` (slow: it compiles the judged batch and a forward-mode rollout):
a resume after a kill takes the recorded judged values and slopes and computes nothing again."""

from __future__ import annotations

import jax
import pandas as pd
import pytest

from fdc_jax.studies import gradient_check as gc
from fdc_jax.studies.stages import Stages

CFG = {"seed": 0, "duration": 0.02, "scales": [0.5], "mu": 100.0, "n_train": 2, "margin": 0.95, "governor": "clip"}


@pytest.mark.slow
def test_a_resumed_check_reads_what_it_recorded(tmp_path, monkeypatch):
    variant = [next(iter(gc.VARIANTS))]
    with jax.enable_x64(True):
        first = gc.slopes(CFG, 1, variant, Stages(tmp_path, CFG, resume=False))
        import fdc_jax.common.devices as devices
        monkeypatch.setattr(devices, "vmap_sharded", lambda *a, **k: pytest.fail("computed again on resume"))
        again = gc.slopes(CFG, 1, variant, Stages(tmp_path, CFG, resume=True))
    pd.testing.assert_frame_equal(first[0], again[0])
    assert list(first[1]) == list(again[1]) and [float(x) for x in first[2]] == [float(x) for x in again[2]]
    assert {p.name for p in (tmp_path / "stages").glob("*.json")} >= {"judged.json"}
