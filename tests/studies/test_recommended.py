"""Recommended gains: the paper's without limits; for given limits, gains derived for the arm and
those limits by our sizing rule, with the governor, validated like any gains and reproducible from
the record a gains file keeps."""

import json

import numpy as np
import pytest

from fdc_jax.control import sizing
from fdc_jax.control.config import DT
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG, load_limits, make_limits
from fdc_jax.model.robot import load_robot
from fdc_jax.studies.gains_file import derivation_from_json, gains_from_json, gains_to_json
from fdc_jax.studies.recommended import limit_scale, recommendation, recommended_gains, rederive

MODELS = sizing.__file__.rsplit("/fdc_jax/", 1)[0] + "/models"
FIELDS = ("K", "D", "b0", "a", "f_cut", "Ka", "Kp", "Ki")


def _limits(scale):
    return {"qd_max_deg": [scale * x for x in PAPER_QD_MAX_DEG], "qdd_max_deg": [scale * x for x in PAPER_QDD_MAX_DEG]}


def _equal(g, h):
    return all(np.array_equal(np.asarray(getattr(g, k)), np.asarray(getattr(h, k))) for k in FIELDS)


def test_without_limits_the_paper():
    g, p = recommended_gains(), paper()
    assert _equal(g, p)
    assert recommendation().config.saturation == "continuous"
    assert recommendation().config.governor == "none"  # the paper's controller as printed
    assert recommendation().derivation is None


@pytest.fixture(scope="module")
def indy7():
    return load_robot(f"{MODELS}/indy7.xml")


@pytest.fixture(scope="module")
def ur5e():
    return load_robot(f"{MODELS}/ur5e.xml")


def _scaled(robot, name, s):
    lim = load_limits(f"{MODELS}/{name}_limits.json", robot.nv)
    return lim.scaled(s)


def test_the_indy7_keeps_the_paper_gains_with_the_governor(indy7):
    for s in (0.5, 0.75, 1.5):
        rec = recommendation(_limits(s), robot=indy7)
        assert rec.scale == pytest.approx(s) and _equal(rec.gains, paper())
        assert rec.config.governor == "clip" and 0 < rec.config.margin < 1 and rec.derivation is None
        assert rec.controller == {"mode": "JD+CFS", "saturation": rec.config.saturation, "governor": "clip",
                                  "margin": rec.config.margin}
    derived = recommendation(_limits(0.5), robot=indy7, derive_indy7=True)
    assert derived.derivation["nric_plant"].endswith("indy7_real.xml") and not _equal(derived.gains, paper())


def test_other_arms_derived_gains_follow_the_limit_scale(ur5e):
    recs = {s: recommendation(_scaled(ur5e, "ur5e", s), robot=ur5e) for s in (0.5, 1.0)}
    for rec in recs.values():
        assert rec.config.governor == "clip" and "OUR sizing rule" in rec.note
        assert rec.derivation["rule"] == sizing.RULE
    half, one = recs[0.5].gains, recs[1.0].gains
    assert float(half.f_cut) == pytest.approx(0.5 * float(one.f_cut))  # the limit scale matters
    assert float(half.b0) == pytest.approx(float(one.b0))  # b0 follows qdd_max / qd_max, unchanged
    np.testing.assert_array_equal(np.asarray(half.K), np.asarray(one.K))


def test_derivation_reproduces_the_gains_through_json(ur5e):
    rec = recommendation(_scaled(ur5e, "ur5e", 0.75), robot=ur5e)
    assert _equal(rederive(rec.derivation), rec.gains)
    text = gains_to_json(rec.gains, controller=rec.controller, derivation=rec.derivation)
    record = derivation_from_json(text)
    assert record["model_sha256"] == rec.derivation["model_sha256"] and len(record["model_sha256"]) == 64
    assert _equal(rederive(json.loads(json.dumps(record))), gains_from_json(text))
    with pytest.raises(ValueError, match="rule"):
        rederive({**record, "rule": "fdc_jax.sizing/0"})


def test_other_arms_get_their_own_gains():
    gains = {}
    for name in ("ur5e", "panda"):
        robot = load_robot(f"{MODELS}/{name}.xml")
        lim = load_limits(f"{MODELS}/{name}_limits.json", robot.nv)
        gains[name] = recommendation(lim, robot=robot).gains
        assert gains[name].nv == robot.nv
    assert float(gains["ur5e"].f_cut) != float(gains["panda"].f_cut)
    assert float(gains["ur5e"].a) != float(gains["panda"].a)


def test_tightest_joint_sets_the_scale(indy7):
    lim = _limits(1.0)
    lim["qdd_max_deg"][2] = 500.0  # one joint at 0.25 x eq. (24)
    assert limit_scale(make_limits(**lim)) == pytest.approx(0.25)
    assert "0.25 x eq. (24)" in recommendation(lim, robot=indy7).note


def test_bad_limits_name_the_problem(indy7):
    with pytest.raises(ValueError, match="qd_max_deg"):
        recommendation({"qd_max": [1] * 6}, robot=indy7)
    with pytest.raises(ValueError, match="qdd_max"):
        recommendation({"qd_max_deg": [100] * 6, "qdd_max_deg": [-1] * 6}, robot=indy7)


def _m_home(robot, model):
    """M at the nominal arm's home posture of a MuJoCo model, by mj_fullM (armature included)."""
    import mujoco
    from fdc_jax.model.ik import home_posture
    d = mujoco.MjData(model)
    d.qpos[:] = home_posture(robot)
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    return M


def test_nric_gains_are_sized_to_the_plant_nric_drives(ur5e):
    """Another arm's Ka is sized to its derived real plant (what `simulate --nric` drives) by default, to the
    nominal model when that is passed as the plant, within the loop bound on that plant; nothing else changes."""
    from fdc_jax.model.real_plant import derive_real_plant
    lim = _scaled(ur5e, "ur5e", 1.0)
    derived, nominal = recommendation(lim, robot=ur5e), recommendation(lim, robot=ur5e, real=ur5e)
    real = derive_real_plant(ur5e).robot
    for rec, plant in ((derived, real.mj_model()), (nominal, ur5e.mj_model())):
        M = _m_home(ur5e, plant)
        np.testing.assert_allclose(rec.derivation["inputs"]["m_nric"], np.diag(M), rtol=1e-9)
        loop = np.max(np.linalg.eigvals(DT * np.linalg.solve(M, np.diag(np.asarray(rec.gains.Ka)))).real)
        assert loop <= sizing.NRIC_LOOP_GAIN + 1e-9  # the bound, at home on the plant it was sized for
    assert not np.allclose(np.asarray(derived.gains.Ka), np.asarray(nominal.gains.Ka))
    assert derived.derivation["nric_plant"].endswith("#derived-real")
    assert nominal.derivation["nric_plant"] == ur5e.path
    for k in ("K", "D", "b0", "a", "f_cut", "Kp", "Ki"):  # the nominal's gains do not depend on the plant
        np.testing.assert_array_equal(np.asarray(getattr(derived.gains, k)), np.asarray(getattr(nominal.gains, k)))
    assert _equal(rederive(derived.derivation), derived.gains)  # the record keeps the plant's inertia


def test_the_refinement_cache_ignores_the_nric_plant(ur5e):
    """The refinement runs on the nominal plant: one cache entry whatever plant sizes Ka, another for
    another nominal input."""
    from fdc_jax.cli.gains import _cache_file
    lim = _scaled(ur5e, "ur5e", 1.0)
    a, b = recommendation(lim, robot=ur5e).derivation, recommendation(lim, robot=ur5e, real=ur5e).derivation
    assert a["inputs"]["m_nric"] != b["inputs"]["m_nric"] and _cache_file(a) == _cache_file(b)
    other = {**a, "inputs": {**a["inputs"], "m_home": [2 * m for m in a["inputs"]["m_home"]]}}
    assert _cache_file(other) != _cache_file(a)
