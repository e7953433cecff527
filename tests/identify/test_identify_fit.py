"""rig.identify on recordings made by independent paths: accuracy, intervals, behaviour.

Lab-like records come from scipy.signal's partial fractions of Eq. (7)
(rig.theory.closed_form.tf_G) convolved with a Poisson train on the sample clock
that starts before the record and runs past its end, with a pure delay, a DC
offset and a transducer of either sign; rig records come from MuJoCo. The
truth is the muscle that made them.
"""

import json
from dataclasses import replace

import numpy as np
import pytest
import scipy.signal

from rig import Load, Muscle
from rig.theory import closed_form as cf
from rig.model import units
from rig.identify import identify, load_inputs, synthetic_recording
from rig.output.identify_report import write_outputs
from rig.io.inputs import InputRecording

from conftest import write_lab_csv

STIFF_FAST = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
TABLE1 = Muscle.from_paper_units(ki=380, kp=103, B=6.4, C=999, beta=13.08)
KEYS = {"ki": "ki_g_per_mm", "kp": "kp_g_per_mm", "B": "B_g_s_per_mm", "C": "C_g",
        "beta": "beta_per_s"}


def truth_paper(m: Muscle) -> dict:
    p = m.to_paper_units()
    out = {KEYS[k]: p[k] for k in KEYS}
    out["k_g_per_mm"] = units.stiffness_from_si(cf.k_effective(m))
    return out


def lab_record(muscle, load, *, seconds=16.0, fs=1000.0, seed=0, noise=0.0, delay=0.002,
               offset=0.05, sign=1, name="lab", stimulus_just_before=False):
    """Independent path: residues of Eq. (7), convolved with counts on the sample clock."""
    rng = np.random.default_rng(seed)
    n, pre = int(seconds * fs), int(3 * fs)
    counts = rng.poisson(20.0 / fs, n + pre + 2000)          # runs past the end too
    if stimulus_just_before:          # 1 ms before the first sample: its response, 2 ms
        counts[pre - 1] += 1          # later, arrives inside the record, unlisted
    num, den = cf.tf_G(muscle, load)
    r, p, _ = scipy.signal.residue(num, den)
    t = np.arange(n + pre) / fs - delay
    h = np.where(t > 0, np.real(np.sum(r[:, None] * np.exp(np.outer(p, np.clip(t, 0, None))),
                                       axis=0)), 0.0)
    y = scipy.signal.fftconvolve(counts[: n + pre].astype(float), h)[pre:pre + n]
    y = y + noise * np.std(y) * rng.standard_normal(n)
    stim = np.repeat(np.arange(n), counts[pre:pre + n]) / fs
    return InputRecording(file=name, force_N=sign * y + offset, interval_s=1 / fs,
                          stimulus_times_s=stim, load=load)


def check_within(d: dict, truth: dict, rel: float, keys=None):
    for key in keys or truth:
        v = d["parameters"][key]["value"]
        assert v is not None, (key, d["parameters"][key])
        assert abs(v / truth[key] - 1.0) < rel, (key, v, truth[key])


def check_intervals(d: dict, truth: dict, n_sigma: float = 4.0):
    """Truth within n_sigma standard errors (half-width/1.96) of the estimate."""
    for key, tv in truth.items():
        e = d["parameters"][key]
        lo, hi = e["ci95"]
        half = max(e["value"] - lo, hi - e["value"])
        assert abs(tv - e["value"]) <= n_sigma * half / 1.96, (key, e, tv)


@pytest.mark.slow
@pytest.mark.parametrize("muscle", [STIFF_FAST, TABLE1], ids=["stiff-fast", "table1"])
def test_exact_on_independent_noise_free_records(muscle):
    """Noise-free lab-like records (train runs on, delay, offset, an inverted transducer):
    all five parameters to round-off of the fit."""
    loads = [Load.from_paper_units(ke=20), Load.from_paper_units(ke=300), Load.isometric()]
    recs = [lab_record(muscle, ld, seed=i, sign=-1 if i == 1 else 1, name=f"r{i}")
            for i, ld in enumerate(loads)]
    res = identify(recs, nthread=1)
    d = res.to_dict()
    assert res.ok
    # exact model, exact data: only the optimiser's tolerance and round-off remain
    check_within(d, truth_paper(muscle), 1e-6)
    assert [r["sign"] for r in d["per_recording"]] == [1, -1, 1]
    for r in d["methods"]["freq"]["diagnostics"]["per_recording"]:
        assert r["joint_delay_s"] == pytest.approx(0.002, abs=1e-9)     # as above


def test_unlisted_stimulus_just_before_the_record():
    """A stimulus 1 ms before the first sample (not in the list) responds 1 ms into the
    record: the samples up to the longest delay are not fitted, so the answer stays exact."""
    loads = [Load.from_paper_units(ke=30), Load.isometric()]
    recs = [lab_record(TABLE1, ld, seed=40 + i, stimulus_just_before=True)
            for i, ld in enumerate(loads)]
    d = identify(recs).to_dict()
    check_within(d, truth_paper(TABLE1), 1e-6)           # noise-free: as exact as above


@pytest.mark.slow
def test_noisy_lab_csvs_through_a_manifest(tmp_path):
    """5 % noise, lab CSVs on disk, a TOML manifest; both methods; intervals contain the
    truth (to 4 sigma: a broken interval or a biased estimate fails, chance does not)."""
    loads = [("ke10.csv", "10", Load.from_paper_units(ke=10)),
             ("ke100.csv", "100", Load.from_paper_units(ke=100)),
             ("ke1000.csv", "9806.65N/m", Load.from_paper_units(ke=1000)),
             ("iso.csv", "inf", Load.isometric())]
    toml = []
    for i, (name, ke, ld) in enumerate(loads):
        rec = lab_record(STIFF_FAST, ld, seed=20 + i, noise=0.05, sign=-1 if i == 2 else 1)
        write_lab_csv(tmp_path / name, rec, t0_s=0.0, comment=None, time_fmt="%.6f", fmt="%.10g")
        toml.append(f'[[recording]]\nfile = "{name}"\nke = "{ke}"\n')
    (tmp_path / "exp.toml").write_text("\n".join(toml))
    recs = load_inputs([tmp_path / "exp.toml"])
    res = identify(recs, method="both", seed=3)
    d = res.to_dict()
    assert res.ok and d["method"] == "both" and set(d["methods"]) == {"freq", "time"}
    assert d["parameters"] == d["methods"]["freq"]["parameters"]
    truth = truth_paper(STIFF_FAST)
    for m in ("freq", "time"):
        check_within(d["methods"][m], truth, 0.02)        # the 2 % target
        check_intervals(d["methods"][m], truth)
    assert d["per_recording"][2]["sign"] == -1
    pw = d["paper_way"]
    assert pw["available"] and pw["B_g_s_per_mm"]["value"] > 9.0 * 1.05   # the line's bias


def test_one_elastic_recording_gives_rates_and_G0_only():
    m = TABLE1
    rec = lab_record(m, Load.from_paper_units(ke=66), seconds=16, noise=0.02, seed=4)
    d = identify([rec]).to_dict()
    for key in KEYS.values():
        assert d["parameters"][key]["value"] is None and "one load" in \
            d["parameters"][key]["reason"]
    r = d["per_recording"][0]
    assert r["alpha_per_s"]["value"] is None and "symmetric" in r["alpha_per_s"]["reason"]
    fast, slow = r["rates_per_s"]
    a, b = cf.alpha(m, Load.from_paper_units(ke=66)), m.beta
    assert fast["value"] > slow["value"]
    g0 = units.force_from_si(cf.G0(m, Load.from_paper_units(ke=66)))
    for est, tv in ((fast, max(a, b)), (slow, min(a, b)), (r["G0_g_s_per_impulse"], g0)):
        lo, hi = est["ci95"]
        # within 4 standard errors (the 95 % half-width is 1.96 of them)
        assert abs(tv - est["value"]) <= 4.0 * (hi - lo) / 2.0 / 1.96, (est, tv)
    # --fix beta tells them apart; ki, kp, B, C stay unidentified (rank 2 < 4)
    d2 = identify([rec], fix={"beta": m.beta}).to_dict()
    r2 = d2["per_recording"][0]
    # the rates' own intervals at 2 % noise in 16 s are ~0.5 %: 1 % is about 4 sigma
    assert r2["beta_per_s"]["value"] == pytest.approx(b, rel=0.01)
    assert r2["alpha_per_s"]["value"] == pytest.approx(a, rel=0.01)
    assert d2["parameters"]["beta_per_s"]["fixed"] is True
    assert d2["parameters"]["ki_g_per_mm"]["value"] is None
    assert "not identifiable" in d2["parameters"]["ki_g_per_mm"]["reason"]


@pytest.mark.slow
def test_mass_and_damped_loads_through_eq7():
    """Eq. (7) with known M and D: a mass load, a damped load and the isometric."""
    loads = [Load.from_paper_units(ke=66, M=300), Load.from_paper_units(ke=66, D=1.0),
             Load.isometric()]
    recs = [lab_record(TABLE1, ld, seed=30 + i, noise=0.01) for i, ld in enumerate(loads)]
    d = identify(recs).to_dict()
    check_within(d, truth_paper(TABLE1), 0.01)       # 1 % noise, 16 s records
    r = d["per_recording"][0]
    assert r["rates_per_s"][0]["value"] is None and "mass" in r["rates_per_s"][0]["reason"]
    # G0 (Eq. 13) of the joint fit at this load: as accurate as C, within 1 %
    assert r["G0_g_s_per_impulse"]["value"] == pytest.approx(
        units.force_from_si(cf.G0(TABLE1, Load.from_paper_units(ke=66))), rel=0.01)


@pytest.mark.slow
def test_rig_recordings_from_mujoco(tmp_path):
    """Block-averaged MuJoCo recordings (rig files); the stored truth is not used."""
    from rig.engines import Condition, simulate
    from rig.model.stimulus import poisson_train
    conds = [Condition(STIFF_FAST, ld, poisson_train(20.0, 12.0, seed=5 + i), average_steps=50)
             for i, ld in enumerate([Load.from_paper_units(ke=100), Load.isometric()])]
    paths = []
    for i, r in enumerate(simulate(conds)):
        paths.append(r.save(tmp_path / f"r{i}.npz"))
    recs = load_inputs(paths)
    # noise-free: the engine's step error (0.1-0.2 %) is all the residual there is; identify
    # fits the stepped model these recordings came from (rig.identify.stepped) and answers
    res = identify(recs)
    d = res.to_dict()
    assert res.ok and d["diagnostics"]["step_error"]["corrected"], d["diagnostics"]["messages"]
    assert any("no measurement noise" in m for m in d["diagnostics"]["messages"])
    # the stepped model's fit leaves the solver's tolerance and the correction's second
    # order (measured ~3e-9 on MuJoCo recordings); 1e-6 is far below the 0.1-0.2 % step error
    check_within(d, truth_paper(STIFF_FAST), 1e-6)
    for r in d["methods"]["freq"]["diagnostics"]["per_recording"]:
        assert abs(r["joint_delay_s"]) < 2e-5            # no delay in a rig recording
    other = Muscle.from_paper_units(ki=1, kp=1, B=1, C=1, beta=1)
    d2 = identify([replace(r, truth=other) for r in recs]).to_dict()
    assert json.dumps(d2) == json.dumps(d)                # the stored truth is never read


@pytest.mark.slow
def test_same_seed_same_dict_and_outputs(tmp_path):
    recs = [synthetic_recording(TABLE1, ld, duration_s=8, seed=i, noise_fraction=0.05,
                                name=f"s{i}")
            for i, ld in enumerate([Load.from_paper_units(ke=30), Load.isometric()])]
    calls = []
    a = identify(recs, seed=11, progress=lambda done, total: calls.append((done, total))).to_dict()
    assert calls[-1][0] == calls[-1][1] and len(calls) == calls[-1][1]   # one call per stage
    b = identify(recs, seed=11, nthread=1).to_dict()
    c = identify(recs, seed=12).to_dict()
    assert json.dumps(a) == json.dumps(b)
    assert a["parameters"] == c["parameters"]              # only the bootstrap uses the seed
    assert a["per_recording"][0]["rates_per_s"] != c["per_recording"][0]["rates_per_s"]
    res = identify(recs, seed=11)
    files = write_outputs(res, tmp_path)
    names = {p.name for p in files}
    assert {"identify.json", "report.md", "recording_0.png", "recording_1.png", "fig2.png",
            "fig3.png"} <= names
    assert json.loads((tmp_path / "identify.json").read_text()) == json.loads(json.dumps(a))
    assert "ki (g/mm)" in (tmp_path / "report.md").read_text()


def test_no_answer_is_reported_not_hidden():
    """Force that does not follow the stimuli: ok is False, values null with the reason."""
    rng = np.random.default_rng(0)
    recs = [replace(synthetic_recording(TABLE1, ld, duration_s=8, seed=i, name=f"n{i}"),
                    force_N=rng.standard_normal(8000))
            for i, ld in enumerate([Load.from_paper_units(ke=30), Load.isometric()])]
    res = identify(recs)
    d = res.to_dict()
    assert not res.ok and d["diagnostics"]["ok"] is False
    assert all(d["parameters"][k]["value"] is None for k in KEYS.values())
    assert any("coherence" in m for m in d["diagnostics"]["messages"])


def test_bad_arguments():
    from rig import ParameterError
    rec = synthetic_recording(TABLE1, Load.isometric(), duration_s=4)
    for kw, match in (({"method": "fast"}, "method"), ({"delay": "2ms"}, "delay"),
                      ({"delay": -1e-3}, "delay"), ({"fix": {"alpha": 3.0}}, "alpha"),
                      ({"fix": {"beta": -1.0}}, "beta"), ({"seed": -1}, "seed")):
        with pytest.raises(ParameterError, match=match):
            identify([rec], **kw)
    with pytest.raises(ParameterError, match="too short"):
        identify([synthetic_recording(TABLE1, Load.isometric(), duration_s=0.2)])


@pytest.mark.slow
def test_rate_and_gain_intervals_cover():
    """A small seeded Monte Carlo of one 8 s record at 5 % noise: the 95 % intervals of
    G0 and of both rates cover the truth in at least 34 of 40 trials (binomial: a true
    95 % falls below that with probability 0.008; the bench pools >= 500 trials)."""
    ke = units.stiffness_to_si(100)
    load = Load(ke=ke)
    truth = (max(cf.alpha(STIFF_FAST, load), STIFF_FAST.beta),
             min(cf.alpha(STIFF_FAST, load), STIFF_FAST.beta),
             units.force_from_si(cf.G0(STIFF_FAST, load)))
    hits = np.zeros(3, dtype=int)
    for s in range(40):
        rec = synthetic_recording(STIFF_FAST, load, duration_s=8, seed=100 + s,
                                  noise_fraction=0.05, delay_s=0.001)
        r = identify([rec], seed=s).to_dict()["per_recording"][0]
        for j, est in enumerate(r["rates_per_s"] + [r["G0_g_s_per_impulse"]]):
            hits[j] += est["ci95"][0] <= truth[j] <= est["ci95"][1]
    assert np.all(hits >= 34), hits
