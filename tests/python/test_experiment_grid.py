"""An experiment's grid run cell by cell by GNU parallel, its folders gathered from two places,
and its preregistered tests checked against SciPy.

A tiny grid (InvertedPendulum-v5, DAC against SAC, 3 seeds of 400 steps) is run twice: once by
`dac experiment run`, once from the lines `dac experiment run --commands` prints, by GNU parallel
(Debian's `parallel`, which setup installs), with half of the run folders then moved to a second
folder as if gathered from another machine. `dac experiment summarize --runs A --runs B` must
write the same curves, table and preregistered tests as the straight run's summary. Each seed's
window mean must be the mean of its run's own metrics.csv rows, and Welch's t and the exact
Mann-Whitney U test must match scipy.stats (1.17) on those values, in every alternative.
"""

import csv
import json
import os
import pathlib
import shutil
import subprocess

import pytest
from scipy import stats

from conftest import dac_binary

GRID = """
name = "tiny"
tasks = ["InvertedPendulum-v5"]
seeds = [0, 1, 2]
steps = 400

[[variants]]
name = "dac"
alpha = 0.5

[[variants]]
name = "sac"
alpha = 1.0

[[preregistered]]
metric = "eval_return"
from = 200
to = 400
variant = "dac"
against = "sac"

[[preregistered]]
metric = "eval_return"
from = 100
to = 300
variant = "sac"
against = "dac"
alternative = "less"

[[preregistered]]
metric = "eval_return"
from = 100
to = 400
variant = "dac"
against = "sac"
alternative = "two-sided"

[train]
learning_starts = 100
warmup_steps = 50
eval_interval = 100
checkpoint_interval = 200

[dac]
hidden = [16, 16]
batch_size = 16
"""

SCIPY_ALTERNATIVE = {"greater": "greater", "less": "less", "two-sided": "two-sided"}


def dac(*args, cwd):
    out = subprocess.run([dac_binary(), *args], capture_output=True, text=True, timeout=600, cwd=cwd)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def summaries(tmp_path_factory):
    work = tmp_path_factory.mktemp("grid")
    (work / "tiny.toml").write_text(GRID)
    dac("experiment", "run", "tiny.toml", "--runs", "straight", "--parallel", "2", "--json", cwd=work)
    dac("experiment", "summarize", "tiny.toml", "--runs", "straight", "--out", "straight_results", cwd=work)

    commands = dac("experiment", "run", "tiny.toml", "--runs", "cells", "--commands", cwd=work).splitlines()
    assert len(commands) == 6, commands
    assert commands[0] == "dac experiment run tiny.toml --runs cells --cell InvertedPendulum-v5/dac/seed_0 --parallel 1"
    parallel = shutil.which("parallel")
    assert parallel, "GNU parallel is missing (launch_scripts/setup.sh installs it)"
    env = dict(os.environ, PATH=f"{pathlib.Path(dac_binary()).parent}:{os.environ['PATH']}")
    ran = subprocess.run(
        [parallel, "--halt", "now,fail=1", "-j", "2"],
        input="\n".join(commands) + "\n",
        capture_output=True,
        text=True,
        cwd=work,
        env=env,
        timeout=600,
    )
    assert ran.returncode == 0, ran.stderr
    assert dac("experiment", "run", "tiny.toml", "--runs", "cells", "--commands", cwd=work) == "", "every cell finished"
    # The SAC runs "come back" from another machine into a folder of their own.
    elsewhere = work / "elsewhere" / "tiny" / "InvertedPendulum-v5"
    elsewhere.mkdir(parents=True)
    shutil.move(work / "cells" / "tiny" / "InvertedPendulum-v5" / "sac", elsewhere / "sac")
    dac(
        "experiment", "summarize", "tiny.toml", "--runs", "cells", "--runs", "elsewhere",
        "--out", "gathered_results", cwd=work,
    )
    return work


@pytest.mark.parametrize("name", ["curves.csv", "table.md", "preregistered.json"])
def test_cells_run_by_gnu_parallel_and_gathered_summarize_as_the_grid_does(summaries, name):
    straight = (summaries / "straight_results" / name).read_text()
    assert straight == (summaries / "gathered_results" / name).read_text()


def test_the_table_reports_the_preregistered_tests_first(summaries):
    table = (summaries / "straight_results" / "table.md").read_text()
    assert table.startswith("## Preregistered\n")
    assert table.index("## Exploratory") > table.index("| InvertedPendulum-v5 | evaluation return, steps 200-400 | dac > sac | 3 / 3 |")


def window_mean(run_dir, start, end):
    with open(run_dir / "metrics.csv") as f:
        rows = [r for r in csv.DictReader(f) if start <= int(r["env_steps"]) <= end]
    return sum(float(r["eval_return"]) for r in rows) / len(rows)


def test_each_seed_and_both_tests_match_the_runs_and_scipy(summaries):
    outcomes = json.loads((summaries / "straight_results" / "preregistered.json").read_text())
    assert len(outcomes) == 3
    runs = summaries / "straight" / "tiny" / "InvertedPendulum-v5"
    tested = 0
    for outcome in outcomes:
        plan = outcome["plan"]
        sides = []
        for side in (outcome["variant"], outcome["against"]):
            assert [seed for seed, _ in side["seeds"]] == [0, 1, 2] and side["incomplete"] == []
            for seed, value in side["seeds"]:
                want = window_mean(runs / side["variant"] / f"seed_{seed}", plan["from"], plan["to"])
                assert value == pytest.approx(want, rel=1e-12, abs=1e-12)
            sides.append([value for _, value in side["seeds"]])
        a, b = sides
        alternative = SCIPY_ALTERNATIVE[plan["alternative"]]
        u = stats.mannwhitneyu(a, b, alternative=alternative, method="exact")
        assert outcome["mann_whitney"]["u"] == u.statistic
        assert outcome["mann_whitney"]["p"] == pytest.approx(u.pvalue, rel=1e-12)
        if outcome["welch"] is None:
            assert len(set(a)) == 1 and len(set(b)) == 1, "Welch's t left out only where neither side varies"
            continue
        t = stats.ttest_ind(a, b, equal_var=False, alternative=alternative)
        assert outcome["welch"]["t"] == pytest.approx(t.statistic, rel=1e-12)
        assert outcome["welch"]["df"] == pytest.approx(t.df, rel=1e-12)
        assert outcome["welch"]["p"] == pytest.approx(t.pvalue, rel=1e-9)
        tested += 1
    assert tested >= 2, "the tiny grid's returns must vary for Welch's t to be checked"
