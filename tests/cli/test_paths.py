"""`fdc-jax paths`: writes loadable .npz files and an index for a 7-DOF arm; bad input is one line, exit 2."""

from __future__ import annotations

import json

import numpy as np

from fdc_jax.cli import main
from fdc_jax.model.robot import MODELS_DIR, load_robot
from fdc_jax.sim.trajectories import load_npz, start_offset, starts_off_path

PANDA = str(MODELS_DIR / "panda.xml")
ARGS = ["--starts", "64", "--duration", "0.5", "--dt", "0.002", "--max-kinds", "1"]


def test_writes_loadable_files(tmp_path, capsys):
    out = tmp_path / "paths"
    assert main(["paths", "--model", PANDA, "--limits", str(MODELS_DIR / "panda_limits.json"),
                 "--out", str(out), "--seed", "2", *ARGS]) == 0
    index = json.loads((out / "index.json").read_text())
    robot = load_robot(PANDA)
    families = {e["family"] for e in index["paths"]}
    assert families == {"crossing", "line", "near", "nonsingular", "random"}
    assert index["kinds"] and index["kinds"][0]["sigma_min"] < 1e-9
    for e in index["paths"]:
        traj = load_npz(out / e["file"], dt=0.002, robot=robot)
        assert traj.q0.shape == (7,) and traj.t.shape == (251,)
        assert not starts_off_path(start_offset(robot, traj)), e["name"]
        assert len(e["q_star_deg"]) == 7 and e["seed"] == 2 and e["speed_fraction"] == 0.5
    assert "wrote" in capsys.readouterr().out


def test_bad_input_is_one_line(tmp_path, capsys):
    for bad in (["--per-kind", "0"], ["--speed-fraction", "2"], ["--duration", "-1"]):
        assert main(["paths", "--model", PANDA, "--out", str(tmp_path), *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error" in err, err
    assert main(["paths", "--model", str(tmp_path / "missing.xml"), "--out", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err
    assert not np.any([p.suffix == ".npz" for p in tmp_path.iterdir()])
