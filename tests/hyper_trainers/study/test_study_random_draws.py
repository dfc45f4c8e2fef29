"""``hyper_trainers.study.random_draws`` on hand-made run folders with known counts, random
search on the convergence figures, and the report of a tiny study with a random setting."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hyper_testing import requires_vivae
from scipy import stats

from hyper_trainers import training
from hyper_trainers.cli import main
from hyper_trainers.runs import plots
from hyper_trainers.runs.folder import config_document, write_population
from hyper_trainers.study import figures, report_page
from hyper_trainers.study import report as report_module
from hyper_trainers.study.config import SettingSpec, StudySpec, run_folder
from hyper_trainers.study.random_draws import (
    COLUMNS,
    draws_for_even_chance,
    random_draws,
    same_evaluations,
)
from hyper_trainers.study.runner import plan

RANDOM = SettingSpec(
    name="rnd", label="random, HyperGP's", algorithm={"name": "random"}, generations=3
)
GP = SettingSpec(name="gp", label="HyperGP", algorithm={"name": "hypergp"}, generations=3)


def make_run(
    folder: Path, generations: list[list[float]], steps_per_draw: int = 100
) -> dict[str, np.ndarray]:
    """A run folder holding ``population.npz`` (the run's own writer) and a ``metrics.csv`` of
    one row per generation: cumulative evaluations and env steps, the best so far."""
    folder.mkdir(parents=True)
    write_population(folder / "population.npz", [np.array(g, dtype=float) for g in generations])
    sizes = np.array([len(g) for g in generations])
    best = np.maximum.accumulate([np.nanmax(g) for g in generations])
    m = {
        "generation": np.arange(len(generations)),
        "best_so_far": best,
        "evaluations": np.cumsum(sizes),
        "env_steps": np.cumsum(sizes) * steps_per_draw,
        "wall_time_s": np.arange(1.0, len(generations) + 1),
    }
    with (folder / "metrics.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(list(m))
        writer.writerows(zip(*(v.tolist() for v in m.values()), strict=True))
    return m


def study(**keys) -> StudySpec:
    return StudySpec(name="draws", settings=(GP, RANDOM), **{"seeds": 3, **keys})


@pytest.fixture
def draws_out(tmp_path) -> Path:
    """Two finished runs of 8 and 10 draws (7 of them at least 0.8, 2 at least 0.9, one NaN)
    and a third not started (no folder): skipped."""
    make_run(run_folder(tmp_path, "rnd", 0), [[0.1, 0.85, 0.2, 0.3], [0.8, 0.5, 0.95, 0.0]])
    make_run(
        run_folder(tmp_path, "rnd", 1),
        [[0.81, 0.82, np.nan], [0.3, 0.91, 0.1], [0.83, 0.2, 0.2, 0.4]],
        steps_per_draw=300,
    )
    return tmp_path


def test_the_share_its_exact_interval_and_the_draws_for_an_even_chance(draws_out):
    """18 draws (8 + 10, a NaN among them: a draw, not past), 7 past 0.8 and 2 past 0.9; the
    interval is Clopper–Pearson's, the beta quantiles of k and n; env steps a draw are the two
    runs' env steps over their draws."""
    rows = random_draws(study(target=0.8, milestones=(0.9,)), draws_out)
    assert [(r["setting"], r["level"]) for r in rows] == [("rnd", 0.8), ("rnd", 0.9)]
    n = 18
    steps = (8 * 100 + 10 * 300) / n
    for row, k in zip(rows, (7, 2), strict=True):
        assert (row["runs"], row["draws"], row["past_level"]) == (2, n, k)
        assert row["share"] == k / n
        expected = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
        assert (row["share_low"], row["share_high"]) == (expected.low, expected.high)
        assert row["share_low"] == pytest.approx(stats.beta.ppf(0.025, k, n - k + 1))
        assert row["share_high"] == pytest.approx(stats.beta.ppf(0.975, k + 1, n - k))
        assert row["env_steps_per_draw"] == pytest.approx(steps)
        n_half = math.log(0.5) / math.log(1 - k / n)
        assert row["draws_for_even_chance"] == pytest.approx(n_half)
        assert row["draws_for_even_chance_low"] < n_half < row["draws_for_even_chance_high"]
        assert row["draws_for_even_chance_low"] == pytest.approx(
            math.log(0.5) / math.log(1 - row["share_high"])
        )
        assert row["env_steps_for_even_chance"] == pytest.approx(n_half * steps)
        assert row["env_steps_for_even_chance_high"] == pytest.approx(
            row["draws_for_even_chance_high"] * steps
        )


def test_draws_for_an_even_chance_of_a_known_share():
    assert draws_for_even_chance(0.5) == pytest.approx(1.0)
    assert round(draws_for_even_chance(0.0007)) == 990
    # 990 draws at 0.0007 give just over an even chance, 989 just under
    assert 1 - 0.9993**990 > 0.5 > 1 - 0.9993**989
    assert draws_for_even_chance(0.0) == math.inf and draws_for_even_chance(1.0) == 0.0


def test_no_draw_past_a_level_is_more_than_the_upper_ends(draws_out):
    """0 of 18 past 0.99: the interval is [0, 1 − 0.025^(1/18)], and the draws needed are more
    than ln ½ / ln(1 − upper) = 18 · ln 2 / ln 40, as the page says."""
    spec = study(target=0.99)
    (row,) = random_draws(spec, draws_out)
    upper = 1 - 0.025 ** (1 / 18)
    assert (row["past_level"], row["share"], row["share_low"]) == (0, 0.0, 0.0)
    assert row["share_high"] == pytest.approx(upper)
    assert row["draws_for_even_chance"] == row["draws_for_even_chance_high"] == math.inf
    assert row["draws_for_even_chance_low"] == pytest.approx(18 * math.log(2) / math.log(40))
    assert row["env_steps_for_even_chance_high"] == math.inf
    (line,) = [r for r in report_page.random_draws_markdown(spec, [row]) if "| 0.99 |" in r]
    assert "| 0 of 18 |" in line and "| more than 3.38 |" in line
    assert f"| 0 [0, {upper * 100:.3g} %] |" in line


def test_no_random_setting_no_draws(draws_out):
    only_gp = StudySpec(name="draws", settings=(GP,), seeds=2)
    assert random_draws(only_gp, draws_out) == []
    assert report_page.random_draws_markdown(only_gp, []) == []


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda p: p.write_bytes(b"PK\x03\x04 not a zip"), "truncated or corrupt"),
        (lambda p: np.savez(p, sizes=np.array([2])), "has no 'fitness' array"),
        (
            lambda p: np.savez(p, fitness=np.zeros((2, 2)), sizes=np.array([4])),
            "'fitness' must be a 1-d array of numbers",
        ),
        (
            lambda p: np.savez(p, fitness=np.zeros(3), sizes=np.array([2, 2])),
            "the sizes do not add up",
        ),
        (
            lambda p: np.savez(p, fitness=np.zeros(4), sizes=np.array([4])),
            "holds 1 generations and metrics.csv 2",
        ),
    ],
)
def test_a_damaged_population_is_one_line_naming_it(draws_out, damage, message):
    path = run_folder(draws_out, "rnd", 0) / "population.npz"
    damage(path)
    with pytest.raises(plots.PlotError) as error:
        random_draws(study(), draws_out)
    assert str(path) in str(error.value) and message in str(error.value)
    assert "\n" not in str(error.value)


def test_random_search_is_read_at_the_other_settings_evaluations(tmp_path):
    """Random runs of 10 draws a generation; the other setting's generations make 6, 12, 18,
    … evaluations. Its generation g is shown at random search's median after 6 (g + 1)
    evaluations: none before random search's first 10, none past its last 30."""
    shown = [
        make_run(tmp_path / "r0", [[0.1] * 10, [0.5] * 10, [0.6] * 10]),
        make_run(tmp_path / "r1", [[0.3] * 10, [0.4] * 10, [0.9] * 10]),
    ]
    other = [make_run(tmp_path / f"o{i}", [[0.0] * 6] * 6) for i in range(3)]
    x, y = same_evaluations(shown, other)
    # evaluations 12, 18 → after 10 (medians 0.2), 24 → after 20 (0.45), 30 → after 30 (0.75)
    assert x.tolist() == [1, 2, 3, 4]
    assert y.tolist() == pytest.approx([0.2, 0.2, 0.45, 0.75])


def test_random_settings_are_dashed_on_the_env_steps_figure(tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(figures, "atomic_save_figure", lambda fig, out: drawn.append(fig))
    curve = (np.array([100.0, 200, 300]), np.array([0.1, 0.4, 0.5]))
    figures.plot_env_steps(study(), tmp_path / "e.png", {"gp": [curve], "rnd": [curve]})
    styles = {line.get_label(): line.get_linestyle() for line in drawn[0].axes[0].get_lines()}
    assert styles["HyperGP (1)"] == "-" and styles["random, HyperGP's (1)"] == "--"


def hand_made_study(out: Path) -> StudySpec:
    """Two HyperGP runs of 4 generations of 4 and two random runs of 2 generations of 5 (4 of
    their 20 draws at least 0.8, 1 at least 0.9), compared."""
    for seed in (0, 1):
        make_run(run_folder(out, "gp", seed), [[0.1 * g + 0.01 * seed] * 4 for g in range(4)])
    make_run(run_folder(out, "rnd", 0), [[0.1, 0.2, 0.3, 0.85, 0.0], [0.5, 0.5, 0.5, 0.5, 0.8]])
    make_run(run_folder(out, "rnd", 1), [[0.2] * 5, [0.95, 0.81, 0.2, 0.2, 0.2]])
    return study(seeds=2, target=0.8, milestones=(0.9,), compare=(("gp", "rnd"),))


def test_the_report_writes_random_draws_and_its_section(tmp_path, monkeypatch):
    """The report of a study with a random setting and a compare pair: random_draws.csv as the
    rows, the page's section after the comparisons, and the HyperGP figure's reference (the
    best controllers' pictures, which need real genotypes, are left out)."""
    out = tmp_path / "out"
    spec = hand_made_study(out)
    monkeypatch.setattr(report_module, "_best_controllers", lambda *args: ([], []))
    drawn: dict[str, list] = {}
    convergence = plots.plot_convergence

    def plot(folders, out, **keys):
        drawn[Path(out).stem] = list(keys["references"])
        return convergence(folders, out, **keys)

    monkeypatch.setattr(plots, "plot_convergence", plot)
    written = report_module.write_report(spec, out, tmp_path / "report", {}, None)
    assert tmp_path / "report" / "random_draws.csv" in written
    with (tmp_path / "report" / "random_draws.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == list(COLUMNS)
    assert [(r["setting"], r["level"], r["draws"], r["past_level"]) for r in rows] == [
        ("rnd", "0.8", "20", "4"),
        ("rnd", "0.9", "20", "1"),
    ]
    assert float(rows[0]["env_steps_per_draw"]) == 100
    assert float(rows[0]["share_high"]) == pytest.approx(
        stats.binomtest(4, 20).proportion_ci(method="exact").high
    )
    md = (tmp_path / "report" / "results.md").read_text()
    assert md.index("## Comparisons") < md.index("## Random draws")
    section = md[md.index("## Random draws") :].split("## Cost")[0]
    assert "n½ = ln 0.5 / ln(1 − share)" in section
    table = [line for line in section.splitlines() if line.startswith("| random")]
    assert len(table) == 2 and "| 0.8 | 2 | 4 of 20 | 20 % [" in table[0]
    # HyperGP's generations make 4, 8, 12, 16 evaluations; random search has 5 and 10
    ((label, x, y),) = drawn["convergence-gp"]
    assert label == "random, HyperGP's, at the same evaluations"
    assert x.tolist() == [1] and y.tolist() == [pytest.approx((0.85 + 0.2) / 2)]
    assert drawn["convergence-rnd"] == []


def hold_their_runs(spec: StudySpec, out: Path) -> None:
    """Each hand-made run folder's config.json: the run its setting and seed define, resolved
    as the study's own runs record it (a study counts no folder that holds another run)."""
    for job in plan(spec, out):
        typed = training.check(job.config)
        document = config_document(typed.to_dict(), job.seed)
        (Path(job.folder) / "config.json").write_text(json.dumps(document))


def test_a_population_damaged_since_the_study_is_one_line(tmp_path, capsys):
    """``--report-only`` on a study whose random run's population no longer matches its
    metrics.csv: exit status 2 and one line naming the file, before any picture is drawn."""
    out = tmp_path / "out"
    spec = hand_made_study(out)
    hold_their_runs(spec, out)
    data = spec.to_dict()
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump(json.loads(json.dumps(data))))
    runs = {f"{s.name}/seed-{k}": {"status": "done"} for s in spec.settings for k in (0, 1)}
    state = {"identity": spec.identity(), "runs": runs, "sessions": []}
    (out / "study.json").write_text(json.dumps(state))
    damaged = run_folder(out, "rnd", 1) / "population.npz"
    np.savez(damaged, fitness=np.zeros(5), sizes=np.array([5]))
    assert main(["study", str(config), "--out", str(out), "--report-only"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(damaged) in err and "holds 1 generations" in err


SHORT = {"env.max_steps": 40}
TINY = {
    "name": "tiny-draws",
    "seeds": 2,
    "milestones": [0.3],
    "compare": [["gp", "rnd"]],
    "settings": [
        {
            "name": "gp",
            "label": "HyperGP",
            "algorithm": {"name": "hypergp", "pop_size": 4, "offspring": 4},
            "generations": 3,
            "set": SHORT,
        },
        {
            "name": "rnd",
            "label": "random, HyperGP's",
            "algorithm": {"name": "random", "initializer": "hypergp", "pop_size": 5},
            "generations": 2,
            "set": SHORT,
        },
    ],
}


@pytest.mark.slow
@requires_vivae
def test_a_real_study_with_a_random_setting(tmp_path):
    """End to end (about 15 s): the draws of real random-search runs, as their population.npz
    holds them, and HyperGP's real evaluations per generation on its figure."""
    config = tmp_path / "study.yaml"
    config.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "out"
    assert main(["study", str(config), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    with (out / "report" / "random_draws.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["setting"], r["level"]) for r in rows] == [("rnd", "0.83"), ("rnd", "0.3")]
    fitness = [plots.read_population(run_folder(out, "rnd", s)) for s in (0, 1)]
    pooled = np.concatenate([f for run in fitness for f in run])
    assert int(rows[0]["draws"]) == pooled.size == 2 * 2 * 5
    for row in rows:
        assert int(row["past_level"]) == int(np.sum(pooled >= float(row["level"])))
    md = (out / "report" / "results.md").read_text()
    section = md[md.index("## Random draws") : md.index("## Cost")]
    assert len([line for line in section.splitlines() if line.startswith("| random")]) == 2
    spec = StudySpec.from_dict(TINY)
    folders = {s.name: [run_folder(out, s.name, k) for k in (0, 1)] for s in spec.settings}
    metrics = {n: [plots.read_metrics(f) for f in fs] for n, fs in folders.items()}
    ((label, x, y),) = figures.random_references(spec, folders, metrics)["gp"]
    assert x.tolist() == [1]  # HyperGP's 8 evaluations after generation 1 (4 + 4), inside 5-10


def test_metrics_without_evaluations_cannot_align_and_say_so(tmp_path):
    out = tmp_path / "out"
    spec = hand_made_study(out)
    folders = {s.name: [run_folder(out, s.name, k) for k in (0, 1)] for s in spec.settings}
    metrics = {n: [plots.read_metrics(f) for f in fs] for n, fs in folders.items()}
    del metrics["gp"][1]["evaluations"]
    with pytest.raises(plots.PlotError, match="seed-1/metrics.csv' has no 'evaluations' column"):
        figures.random_references(spec, folders, metrics)
