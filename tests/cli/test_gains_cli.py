"""`fdc-jax gains` on arms other than the paper's setting: derived gains (our sizing rule) that differ
by arm and by limit scale, are valid gains, say that they are ours, and reproduce from the file."""

import json
from pathlib import Path

import numpy as np
import pytest

from fdc_jax.studies.gains_file import gains_from_json
from fdc_jax.studies.recommended import rederive

MODELS = Path(__file__).resolve().parents[2] / "models"
FIELDS = ("K", "D", "b0", "a", "f_cut", "Ka", "Kp", "Ki")


def _gains(main, out, *args):
    rc, err = main("gains", "--no-check", "--no-refine", *args, "--out", out)
    assert rc == 0, err
    return json.loads(Path(out).read_text()), err


def test_panda_and_ur5e_get_different_valid_gains(main, tmp_path):
    files = {}
    for name, nv in (("panda", 7), ("ur5e", 6)):
        obj, err = _gains(main, tmp_path / f"{name}.json", "--model", MODELS / f"{name}.xml")
        assert "OUR sizing rule" in err and "not the paper's" in err
        assert obj["derivation"]["rule"] == "fdc_jax.sizing/3" and "not the paper's" in obj["derivation"]["note"]
        assert obj["controller"]["governor"] == "clip"
        g = gains_from_json(tmp_path / f"{name}.json")  # valid: make_gains' checks
        assert g.nv == nv
        for k in FIELDS:  # the record reproduces every gain
            np.testing.assert_array_equal(np.asarray(getattr(rederive(obj["derivation"]), k)), np.asarray(getattr(g, k)))
        files[name] = obj
    assert files["panda"]["f_cut"] != files["ur5e"]["f_cut"] and files["panda"]["a"] != files["ur5e"]["a"]
    assert files["panda"]["derivation"]["model_sha256"] != files["ur5e"]["derivation"]["model_sha256"]


def test_nric_gains_follow_the_real_model(main, tmp_path):
    """Ka is sized to the plant NRIC drives: the derived real plant by default, --real-model where given."""
    from fdc_jax.control.sizing import sized_values, sizing_from_dict
    derived, err = _gains(main, tmp_path / "derived.json", "--model", MODELS / "ur5e.xml")
    assert "NRIC sized to the plant it drives (derived from the nominal model)" in err
    given, err = _gains(main, tmp_path / "given.json", "--model", MODELS / "ur5e.xml", "--real-model",
                        MODELS / "ur5e.xml")
    assert f"NRIC sized to the plant it drives ({MODELS / 'ur5e.xml'})" in err
    assert derived["derivation"]["nric_plant"].endswith("#derived-real")
    assert given["derivation"]["nric_plant"] == str(MODELS / "ur5e.xml")
    for obj in (derived, given):  # the rule on the recorded inputs of that plant (fdc_jax.control.sizing)
        np.testing.assert_allclose(obj["Ka"], sized_values(sizing_from_dict(obj["derivation"]["inputs"]))["Ka"],
                                   rtol=1e-12)
    np.testing.assert_allclose(given["derivation"]["inputs"]["m_nric"], given["derivation"]["inputs"]["m_home"],
                               rtol=1e-7)  # the nominal model as the plant: its own inertia (MuJoCo C, chain terms)
    assert derived["Ka"] != given["Ka"]
    assert (derived["f_cut"], derived["b0"], derived["a"], derived["K"]) == (given["f_cut"], given["b0"], given["a"],
                                                                             given["K"])


def test_limit_scale_matters(main, tmp_path):
    base = json.loads((MODELS / "ur5e_limits.json").read_text())
    objs = {}
    for s in (1.0, 0.5):
        lim = tmp_path / f"lim_{s}.json"
        lim.write_text(json.dumps({k: [s * x for x in base[k]] for k in ("qd_max_deg", "qdd_max_deg")}))
        objs[s], err = _gains(main, tmp_path / f"g_{s}.json", "--model", MODELS / "ur5e.xml", "--limits", lim)
        assert f"limit scale {0.55 * s:.3g} x eq. (24)" in err  # UR's 1100 deg/s^2 on J2 against eq. (24)'s 2000
    assert objs[0.5]["f_cut"] == pytest.approx(0.5 * objs[1.0]["f_cut"])


def test_the_indy7_keeps_the_paper_gains(main, tmp_path):
    for extra in ([], ["--limits", MODELS / "ur5e_limits.json"]):  # the paper's setting; the Indy7 at other limits
        rc, err = main("gains", *extra, "--out", tmp_path / "p.json")
        obj = json.loads((tmp_path / "p.json").read_text())
        assert rc == 0 and "the paper's gains" in err and "derivation" not in obj
        assert obj["b0"] == 50.0 and obj["a"] == pytest.approx(1 / 25) and obj["f_cut"] == 300.0
    assert obj["controller"]["governor"] == "clip"


@pytest.mark.slow
def test_the_check_on_held_out_paths(main, tmp_path):
    rc, err = main("gains", "--model", MODELS / "ur5e.xml", "--out", tmp_path / "c.json")
    obj = json.loads((tmp_path / "c.json").read_text())
    assert rc == 0 and "check, derived" in err
    gm = {k: v["gm_err_mm"] for k, v in obj["check"]["results"].items()}
    assert obj["check"]["derived_over_indy7_constants"] == pytest.approx(gm["derived"] / gm["indy7_constants"])
    assert f"derived / indy7_constants = {gm['derived'] / gm['indy7_constants']:.3g}" in err
    res = obj["check"]["results"]["derived"]
    assert len(res["paths"]) == len(obj["check"]["paths"]) >= 1
    assert all(not r["diverged"] and r["peak_ratio"] <= obj["controller"]["margin"] + 1e-9 for r in res["paths"].values())


@pytest.mark.slow
def test_refine_keeps_a_pick_the_file_reproduces(main, tmp_path):
    from fdc_jax.studies import sizing_refine as sr
    rc, err = main("gains", "--no-check", "--model", MODELS / "ur5e.xml", "--out", tmp_path / "r.json")  # refines
    obj = json.loads((tmp_path / "r.json").read_text())
    assert rc == 0 and "refined on" in err, err
    f = obj["derivation"]["refined"]["factors"]
    assert obj["derivation"]["refined"]["paths_info"]["seed"] == sr.REFINE_SEED
    assert f["a"] in sr.A_FACTORS and f["b0"] in sr.B0_FACTORS and f["f_cut"] in sr.F_CUT_FACTORS
    g = gains_from_json(tmp_path / "r.json")
    for k in FIELDS:
        np.testing.assert_allclose(np.asarray(getattr(rederive(obj["derivation"]), k)), np.asarray(getattr(g, k)),
                                   rtol=1e-15)
    rc, err = main("gains", "--no-refine", "--no-check", "--model", MODELS / "ur5e.xml", "--out", tmp_path / "n.json")
    assert rc == 0 and "refined on" not in err and "refined" not in json.loads((tmp_path / "n.json").read_text())[
        "derivation"]


def test_simulate_defaults_to_what_gains_recommends(main, tmp_path):
    import mujoco
    m = mujoco.MjModel.from_xml_path(str(MODELS / "ur5e.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    quat, T = np.zeros(4), 40
    mujoco.mju_mat2Quat(quat, d.site_xmat[0])
    np.savez(tmp_path / "hold.npz", t=0.0005 * np.arange(T), p=np.tile(d.site_xpos[0], (T, 1)),
             quat=np.tile(quat, (T, 1)), q0=d.qpos.copy())
    _gains(main, tmp_path / "rule.json", "--model", MODELS / "ur5e.xml")  # --no-refine: the rule's point
    rc, err = main("gains", "--no-check", "--model", MODELS / "ur5e.xml", "--out", tmp_path / "refined.json")
    assert rc == 0, err
    runs = {}
    for name, extra in (("default", []), ("refined", ["--gains", tmp_path / "refined.json"]),
                        ("no_refine", ["--no-refine"]), ("rule", ["--gains", tmp_path / "rule.json"])):
        rc, err = main("simulate", "--trajectory", tmp_path / "hold.npz", "--model", MODELS / "ur5e.xml",
                       "--out", tmp_path / f"run_{name}.json", *extra)
        assert rc == 0, err
        runs[name] = json.loads((tmp_path / f"run_{name}.json").read_text())
    assert "OUR sizing rule" in runs["default"]["gains"] and "governor clip" in runs["default"]["controller"]
    assert "refined on the arm's own paths" in runs["default"]["gains"]
    refined = json.loads((tmp_path / "refined.json").read_text())
    rule = json.loads((tmp_path / "rule.json").read_text())
    assert refined["derivation"]["refined"]["pick"] in runs["default"]["gains"]  # the same pick as `gains` made
    if refined["derivation"]["refined"]["pick"] != "a x1, b0 x1, f_cut x1":
        assert (refined["a"], refined["b0"], refined["f_cut"]) != (rule["a"], rule["b0"], rule["f_cut"])
    for default, file in (("default", "refined"), ("no_refine", "rule")):
        assert runs[default]["pos_err_mean_mm"] == pytest.approx(runs[file]["pos_err_mean_mm"], rel=1e-12)


def test_the_checks_ratio_says_which_set_diverged():
    import math
    from fdc_jax.cli.gains import _ratio
    assert _ratio(2.0, 4.0) == 0.5
    assert _ratio(None, 4.0) == math.inf and _ratio(2.0, None) == 0.0 and math.isnan(_ratio(None, None))
