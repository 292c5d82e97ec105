"""`fdc-jax frontier`: the JSON and chart of a sweep folder, --ref, --reference-front, bad input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from fdc_jax.studies.front_report import measure_front


def _rows(n_sets=40, n_paths=2) -> pd.DataFrame:
    """A sweep's rows: f_cut buys accuracy and costs joint-rate peaks."""
    rng = np.random.default_rng(5)
    f_cut = np.exp(rng.uniform(np.log(10), np.log(3000), n_sets))
    g = np.repeat(np.arange(n_sets), n_paths)
    qdd = f_cut[g] / 300.0 * rng.uniform(0.8, 1.2, len(g))
    return pd.DataFrame({"row_id": np.arange(len(g)), "gain_set": g, "f_cut": f_cut[g], "diverged": False,
                         "pos_err_rms_mm": 30.0 / np.log(f_cut[g]) + rng.normal(0, 0.3, len(g)),
                         "qd_ratio_max": 0.5 * qdd, "qdd_ratio_max": qdd})


def test_cli(main, tmp_path):
    path = tmp_path / "sweep"
    path.mkdir()
    _rows().to_parquet(path / "results.parquet")
    rc, err = main("frontier", path, "--out", tmp_path / "o", "--ref", "40,60")
    assert rc == 0, err
    d = json.loads((tmp_path / "o" / "front.json").read_text())
    assert d["ref"] == [40.0, 60.0] and d["hypervolume"] == pytest.approx(measure_front(_rows(), ref=[40, 60]).hypervolume)
    assert (tmp_path / "o" / "front.png").is_file()
    rc, err = main("frontier", path, "--out", tmp_path / "p", "--reference-front", tmp_path / "o" / "front.json")
    assert rc == 0 and json.loads((tmp_path / "p" / "front.json").read_text())["igd_plus"] == 0.0
    for bad, msg in ((["--ref", "1"], "--ref needs 2"), (["--ref", "a,b"], "--ref must be"),
                     (["--objectives", "x,y"], "objectives must")):
        rc, err = main("frontier", path, "--out", tmp_path / "q", *bad)
        assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1
    rc, err = main("frontier", tmp_path / "none", "--out", tmp_path / "q")
    assert rc == 2 and "does not exist" in err
