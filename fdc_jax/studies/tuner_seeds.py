"""`studies/tuner_seeds.py`: one compare_tuners study repeated with other tuner seeds: each tuner's spread, and how often one beats another.
Each `--seed N=DIRS` names the result folders (`studies/compare_tuners.py --tuner-seed N`) that hold
the rows of tuner seed N; a seed's rows may come from several folders of one study (the samplers in
one process, the gradient tuner in another: they must share the paths, payloads and budget, which
is checked on their configs, `methods` and the gradient tuner's own keys aside). A method found in
several folders of a seed takes the last folder's row; a folder given as LABEL:DIR names its
tuners "LABEL METHOD" instead (a variant of a tuner beside the tuner itself). The paper's rows do not depend on the tuner
seed and are kept once.

Writes DIR/seeds.csv (one row per method and seed) and DIR/summary.md: per method, the mean, min
and max over seeds of the fraction of held-out crossings inside, of all held-out paths inside
(crossings and figure-eights), the mean position error on the crossings [mm], and holdout_J_mix;
and for every two tuners A and B the share of seed pairs (A's seed i, B's seed j) in which A meets
the bar of docs/studies.md against B: lower held-out error on the crossings at an equal or higher fraction
of them inside (and A against the paper's gains under the study's controller); and whether the
tuners' objective ranks what the bar judges: over every distinct pick (each tuner and seed, and the paper's
gains under the study's controller once), Spearman's rank correlation of the training J with each
held-out measure, and of each gain with the fraction of crossings inside (`alignment`). A tuner
can only be as good on the bar as J is a guide to it: where a lower J goes with fewer paths
inside, the tuner that lowers J most loses on the bar. `--tails` (a `studies/peak_tails.py`
peak_tails.csv of the picks on the training paths) ranks the training tail too: each pick's
median peak ratio and its tail means CVaR_0.1 and CVaR_0.5 against the fraction inside.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd

from fdc_jax.studies.compare_config import GRADIENT_ONLY_KEYS  # folders of one study may differ in these keys
from fdc_jax.studies.compare_rows import PAPER_ROWS, beats, gain_key
from fdc_jax.studies.judge import PARAMS

METRICS = ("inside_all", "inside_heldout", "err_mm_all", "holdout_J_mix")


def seed_arg(text: str) -> tuple[int, list[tuple[str, Path]]]:
    """N=[LABEL:]DIR[,[LABEL:]DIR...] -> (N, [(label or "", dir)])."""
    seed, sep, dirs = text.partition("=")
    if not sep or not seed.strip().isdigit() or not dirs.strip():
        raise argparse.ArgumentTypeError(f"expected N=[LABEL:]DIR[,...], got {text!r}")
    out = []
    for d in (d.strip() for d in dirs.split(",") if d.strip()):
        label, colon, rest = d.partition(":")
        out.append((label, Path(rest)) if colon and label and "/" not in label else ("", Path(d)))
    return int(seed), out


def read_seed(seed: int, dirs: list[tuple[str, Path]], study: dict | None) -> tuple[pd.DataFrame, dict]:
    """The rows of one tuner seed from its (label, folder)s, with `inside_heldout`; a label names
    the folder's tuners "LABEL METHOD". `study`: the config every folder must match outside
    GRADIENT_ONLY_KEYS (None: the first folder's)."""
    frames = []
    for label, d in dirs:
        for f in ("results.csv", "picks.json"):
            if not (d / f).is_file():
                raise ValueError(f"seed {seed}: {d} has no {f}")
        meta = json.loads((d / "picks.json").read_text())
        cfg = {k: v for k, v in meta["config"].items() if k not in GRADIENT_ONLY_KEYS}
        study = cfg if study is None else study
        if cfg != study:
            diff = sorted(k for k in set(cfg) | set(study) if cfg.get(k) != study.get(k))
            raise ValueError(f"seed {seed}: {d} is another study (its config differs in {', '.join(diff)})")
        if int(meta["config"].get("tuner_seed", meta["config"]["seed"])) != seed:
            raise ValueError(f"seed {seed}: {d} was tuned with tuner seed "
                             f"{meta['config'].get('tuner_seed', meta['config']['seed'])}")
        df = pd.read_csv(d / "results.csv")
        n_cross = sum(meta["n_holdout"].values())
        n_ns = int(meta.get("n_holdout_nonsingular", 0))
        ns = df["heldout_ns_inside"] if n_ns else 0.0
        df["inside_heldout"] = (n_cross * df["inside_all"] + n_ns * ns) / (n_cross + n_ns)
        if label:
            df["method"] = [m if m in PAPER_ROWS else f"{label} {m}" for m in df["method"]]
        frames.append(df.assign(folder=str(d)))
    df = pd.concat(frames).drop_duplicates("method", keep="last")
    return df.assign(tuner_seed=seed), study


def summarize(rows: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per method: its seeds and the mean, min and max of METRICS over them; and the bar matrix:
    row A, column B, "won / pairs" over the seed pairs (A's seed i, B's seed j) in which A beats B
    (`beats`), the paper's gains under the study's controller a column of one seed."""
    tuners = rows[~rows.method.isin(PAPER_ROWS)]
    paper = rows[rows.method.isin(PAPER_ROWS)].drop_duplicates("method")
    agg = []
    for method, g in itertools.chain(paper.groupby("method", sort=False), tuners.groupby("method", sort=False)):
        r = {"method": method, "seeds": len(g)}
        for m in METRICS:
            r.update({f"{m}_mean": g[m].mean(), f"{m}_min": g[m].min(), f"{m}_max": g[m].max()})
        agg.append(r)
    names = list(dict.fromkeys(tuners.method))
    against = {n: tuners[tuners.method == n] for n in names}
    against.update({n: paper[paper.method == n] for n in PAPER_ROWS[1:] if (paper.method == n).any()})
    matrix = []
    for a in names:
        row = {"method": a}
        for b, gb in against.items():
            if b == a:
                row[b] = "-"
                continue
            won = [beats(x, y) for (_, x), (_, y) in itertools.product(against[a].iterrows(), gb.iterrows())]
            row[b] = f"{sum(won)} / {len(won)}"
        matrix.append(row)
    return pd.DataFrame(agg), pd.DataFrame(matrix)


TAIL_COLUMNS = ("train_q50", "train_cvar10", "train_cvar50")  # from peak_tails.py on the training paths (`with_tails`)


def distinct_picks(rows: pd.DataFrame) -> pd.DataFrame:
    """Each distinct gain set in `rows` once (the paper's gains under the study's controller among
    them, its other row left out: it has no training J). Tuners that return the same gains (a
    gradient run that never moved, a CMA-ES pick at its start) share the study's paths, so their
    rows are copies: counting them again would make a rank correlation look surer than it is."""
    picks = pd.concat([rows[~rows.method.isin(PAPER_ROWS)],
                       rows[rows.method == PAPER_ROWS[1]].drop_duplicates("method")], ignore_index=True)
    return picks[~gain_key(picks).duplicated()].reset_index(drop=True)


def alignment(rows: pd.DataFrame) -> pd.DataFrame:
    """Spearman's rho (and its p-value) over the distinct picks in `rows` (`distinct_picks`) of
    train_J against each held-out measure, and of each gain (and TAIL_COLUMNS, where `with_tails`
    added them) against inside_all. rho > 0 against inside_all: lower J, fewer inside."""
    from scipy.stats import spearmanr
    picks = distinct_picks(rows)
    pairs = [("train_J", m) for m in ("inside_all", "err_mm_all", "holdout_J_mix")] + \
            [(g, "inside_all") for g in (*PARAMS, *TAIL_COLUMNS) if g in picks]
    out = []
    for x, y in pairs:
        ok = picks[[x, y]].dropna()
        ranked = len(ok) > 2 and ok[x].nunique() > 1 and ok[y].nunique() > 1  # else rho is undefined
        rho, p = spearmanr(ok[x], ok[y]) if ranked else (np.nan, np.nan)
        out.append({"x": x, "y": y, "picks": len(ok), "spearman_rho": float(rho), "p_value": float(p)})
    return pd.DataFrame(out)


def with_tails(rows: pd.DataFrame, tails: pd.DataFrame) -> pd.DataFrame:
    """rows with TAIL_COLUMNS: the training paths' median peak ratio and tail means CVaR_0.1 and
    CVaR_0.5 of each pick (peak_tails.csv of `studies/peak_tails.py`, its "training" rows, matched
    on the gains; NaN for a pick it did not judge). The tail the training paths show, beside
    what the held-out paths did: does it rank the bar where J does not?"""
    t = tails[tails["paths"] == "training"].copy()
    t["key"] = gain_key(t)
    t = t.drop_duplicates("key").set_index("key")[["q50", "cvar10", "cvar50"]]
    t.columns = list(TAIL_COLUMNS)
    return pd.concat([rows.reset_index(drop=True), t.reindex(gain_key(rows)).reset_index(drop=True)], axis=1)


GRADIENT_RUNS = {"gradient": "gradient", "sobol+gradient": "warm_gradient"}  # method -> its run folder's tag


def first_steps(rows: pd.DataFrame) -> pd.DataFrame:
    """Per gradient pick (a method whose last word is in GRADIENT_RUNS, its run folder beside the
    seed's results): the steps it took, and the factor by which its first taken step moved each
    gain (gain after / gain before; history.csv holds each step's incoming gains, summary.json the
    tuned ones after the last). Says whether the tuner moves at all and where its first step sends
    the gains; NaN factors: no step was taken. A pick whose folder holds no run (rows copied without
    it) is left out; one with several runs of its tag is refused."""
    out = []
    for _, r in rows.iterrows():
        tag = GRADIENT_RUNS.get(str(r.method).split(" ")[-1])
        if tag is None or "folder" not in r:
            continue
        runs = sorted(Path(r.folder).glob(f"{tag}_s*/history.csv"))
        if not runs:
            continue
        if len(runs) > 1:
            raise ValueError(f"{r.method}, seed {r.tuner_seed}: expected one {tag}_s*/history.csv "
                             f"in {r.folder}, found {len(runs)}")
        h = pd.read_csv(runs[0])
        tuned = json.loads((runs[0].parent / "summary.json").read_text())["tuned"]
        taken = np.flatnonzero(h["step_taken"].to_numpy() > 0)
        row = {"tuner_seed": r.tuner_seed, "method": r.method, "steps": len(h), "taken": len(taken)}
        for g in PARAMS:
            if len(taken):
                i = taken[0]
                after = h[g].iloc[i + 1] if i + 1 < len(h) else tuned[g]
                row[g] = after / h[g].iloc[i]
            else:
                row[g] = np.nan
        out.append(row)
    return pd.DataFrame(out, columns=["tuner_seed", "method", "steps", "taken", "f_cut", "b0", "a"])


def gather(seed_dirs, tails: str | None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(rows of every seed, `with_tails` where `tails` names a peak_tails.csv; the gradient picks'
    `first_steps`) from [(seed, [(label, folder)])]. A bad folder or file -> ValueError."""
    frames, study = [], None
    for seed, dirs in seed_dirs:
        df, study = read_seed(seed, dirs, study)
        frames.append(df)
    rows = pd.concat(frames, ignore_index=True)
    steps = first_steps(rows)
    if tails:
        if not Path(tails).is_file():
            raise ValueError(f"--tails: no such file {tails}")
        rows = with_tails(rows, pd.read_csv(tails))
    return rows, steps


KEEP = ("tuner_seed", "method", "f_cut", "b0", "a", "train_J", *METRICS, "heldout_ns_inside", "err_mm_wrist",
        "err_mm_elbow", "err_mm_shoulder", "heldout_ns_err_mm", "nonsingular_err_vs_paper", *TAIL_COLUMNS)


def write(out: Path, rows: pd.DataFrame, steps: pd.DataFrame, seeds) -> None:
    """out/seeds.csv (KEEP's columns of `rows`) and out/summary.md (`summarize`, `alignment`, `first_steps`),
    and the same tables on stdout."""
    from fdc_jax.common.files import markdown_table
    agg, matrix = summarize(rows)
    out.mkdir(parents=True, exist_ok=True)
    keep = [c for c in KEEP if c in rows]
    rows[keep].to_csv(out / "seeds.csv", index=False)
    text = (f"Tuner seeds {sorted(seeds)}; the paper's rows do not depend on them.\n\n"
            + markdown_table(agg.round(4)) + "\n\nSeed pairs in which the row's tuner beats the column's (lower "
            "held-out crossing error at an equal or higher fraction of them inside), won / pairs:\n\n"
            + markdown_table(matrix) + "\n\nDoes J rank what the bar judges? Spearman's rank correlation over "
            "every distinct pick (rho > 0 against inside_all: the picks with the lower training J keep fewer paths inside):\n\n"
            + markdown_table(alignment(rows).round(3)) + f"\n\nover {len(distinct_picks(rows))} distinct gain sets"
            " (tuners that returned the same gains counted once).")
    if len(steps):
        text += ("\n\nThe gradient picks: steps run and taken (a refused step leaves the gains), and the factor "
                 "by which the first taken step moved each gain:\n\n" + markdown_table(steps.round(3)))
    (out / "summary.md").write_text(text + "\n")
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(rows[keep].round(4).to_string(index=False))
        print(agg.round(4).to_string(index=False))
        print(matrix.to_string(index=False))
