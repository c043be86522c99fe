"""The cross-set summary on hand-written runs.csv files: its numbers, and its one-line errors."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from tb3rl.analysis.statistics import probability_of_improvement
from tb3rl.analysis.summary import write_summary
from tb3rl.analysis.tables import RUNS_CSV_ALONG, RUNS_CSV_FIELDS
from tb3rl.errors import UserInputError

ROOT = Path(__file__).resolve().parent.parent

# (world, algo) -> per-seed SR; every DDQN run of the second world beats every DQN run
FIRST_REPORT = {("first", "dqn"): [100.0, 98.0, 100.0], ("first", "ddqn"): [100.0, 100.0, 99.0]}
SECOND_REPORT = {("second", "dqn"): [80.0, 85.0, 90.0], ("second", "ddqn"): [95.0, 96.0, 97.0]}


def write_runs(
    folder: Path,
    cells: dict[tuple[str, str], list[float]],
    first_seed: int = 1,
    episodes: int = 3000,
    along: dict[tuple[str, str], list[float | str]] | None = None,
) -> Path:
    """A runs.csv; with ``along``, its optional along-training column ("" for a run without one)."""
    folder.mkdir(parents=True)
    with (folder / "runs.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*RUNS_CSV_FIELDS, *([RUNS_CSV_ALONG] if along else [])])
        for (world, algo), rates in cells.items():
            for index, rate in enumerate(rates):
                extra = [along[(world, algo)][index]] if along else []
                writer.writerow([world, algo, first_seed + index, episodes, rate, 15.0, *extra])
    return folder


def test_a_set_spanning_two_reports_is_summarised_per_world_and_over_worlds(tmp_path: Path) -> None:
    first, second = write_runs(tmp_path / "a", FIRST_REPORT), write_runs(tmp_path / "b", SECOND_REPORT)
    only_first = write_runs(tmp_path / "c", {("first", "dqn"): [90.0, 100.0]})
    result = write_summary({"authors": [first, second], "other": [only_first]}, tmp_path / "out")
    text = result["markdown"].read_text()
    assert "| second | DDQN | 96.0 +- 2.5 (3) | not run | 100 |" in text  # t(0.975, 2) * 1 / sqrt(3) = 2.48
    assert "| first | DQN | 99.3 +- 2.9 (3) | 95.0 +- 63.5 (2) | 100 |" in text
    by_worlds = {(r["set"], r["worlds"]): r["p_ddqn_better"] for r in result["rows"]}
    assert by_worlds[("authors", "second")] == (1.0, 1.0, 1.0)  # no resample can reverse a complete win
    expected_first = probability_of_improvement(FIRST_REPORT[("first", "ddqn")], FIRST_REPORT[("first", "dqn")])
    point, low, high = by_worlds[("authors", "all worlds")]
    assert point == pytest.approx((expected_first + 1.0) / 2) and low <= point <= high
    assert by_worlds[("other", "first")] is None  # one algorithm only: nothing to compare
    rows = list(csv.DictReader(result["csv"].open()))
    assert {"authors", "other"} == {r["set"] for r in rows}
    assert any(r["worlds"] == "all worlds" and r["statistic"] == "p_improvement" for r in rows)


def test_more_seeds_of_a_cell_in_a_second_report_extend_the_set(tmp_path: Path) -> None:
    first = write_runs(tmp_path / "a", FIRST_REPORT)
    more = write_runs(tmp_path / "b", {("first", "dqn"): [90.0, 94.0]}, first_seed=4)
    result = write_summary({"ten seeds": [first, more]}, tmp_path / "out")
    text = result["markdown"].read_text()
    # seeds 1-5: 100, 98, 100, 90, 94 -> mean 96.4; DDQN keeps its 3 seeds
    assert "| first | DQN | 96.4 +- " in text and " (5) | 100 |" in text
    assert "| first | DDQN | 99.7 +- 1.4 (3) | 100 |" in text


def test_another_algorithm_is_compared_with_dqn_and_ddqn_where_they_ran(tmp_path: Path) -> None:
    # PPO in both worlds; DQN only in the first (its second-world runs in a report still to come)
    first = {**FIRST_REPORT, ("first", "ppo"): [100.0, 100.0, 97.0]}
    second = {("second", "ddqn"): SECOND_REPORT[("second", "ddqn")], ("second", "ppo"): [80.0, 85.0, 90.0]}
    result = write_summary(
        {"ac": [write_runs(tmp_path / "a", first), write_runs(tmp_path / "b", second)]}, tmp_path / "out"
    )
    rows = {row["worlds"]: row for row in result["challengers"]}
    assert set(rows) == {"first", "second", "all worlds"} and {r["algo"] for r in rows.values()} == {"ppo"}
    expected = probability_of_improvement(first[("first", "ppo")], first[("first", "dqn")])
    assert rows["first"]["p_over_dqn"][0] == pytest.approx(expected)
    assert rows["second"]["p_over_dqn"] is None and rows["all worlds"]["p_over_dqn"] is None
    assert rows["second"]["p_over_ddqn"] == (0.0, 0.0, 0.0)  # every DDQN run beats every PPO run
    assert rows["all worlds"]["runs"] == 6
    text = result["markdown"].read_text()
    assert "| ac | second | ppo | 3 | 85.0 [80.0, 90.0] | - | - | 0.00 [0.00, 0.00] | DDQN better |" in text
    pairs = {(r["worlds"], r["algo_or_pair"]) for r in csv.DictReader(result["csv"].open())}
    assert {("first", "ppo>dqn"), ("second", "ppo>ddqn"), ("all worlds", "ppo")} <= pairs
    assert ("second", "ppo>dqn") not in pairs


def test_along_training_scores_are_compared_where_every_run_of_both_cells_has_one(tmp_path: Path) -> None:
    along = {("first", "dqn"): [90.0, 92.0, 94.0], ("first", "ddqn"): [95.0, 96.0, 97.0]}
    with_along = write_runs(tmp_path / "a", FIRST_REPORT, along=along)
    result = write_summary({"along": [with_along]}, tmp_path / "out")
    rows = {row["score"]: row for row in result["rows"]}
    assert rows["along"]["p_ddqn_better"] == (1.0, 1.0, 1.0)  # every DDQN run learned faster
    assert "| along | first | mean along training | 92.0 [90.0, 94.0] | 96.0 [95.0, 97.0] | 1.00" in (
        result["markdown"].read_text()
    )
    assert any(r["statistic"] == "p_improvement_along" for r in csv.DictReader(result["csv"].open()))
    # one DDQN seed without periodic evaluations: no along-training comparison, the final one stays
    gap = write_runs(tmp_path / "b", FIRST_REPORT, along={**along, ("first", "ddqn"): [95.0, "", 97.0]})
    result = write_summary({"gap": [gap]}, tmp_path / "out2")
    rows = {row["score"]: row for row in result["rows"]}
    assert rows["along"]["p_ddqn_better"] is None and rows["along"]["iqm_ddqn"] is None
    assert rows["final"]["p_ddqn_better"] is not None
    bad = write_runs(tmp_path / "c", FIRST_REPORT, along={**along, ("first", "ddqn"): [95.0, 101.0, 97.0]})
    with pytest.raises(UserInputError, match=r"line 6: sr_along is not a number in 0-100\)$"):
        write_summary({"bad": [bad]}, tmp_path / "out3")


def test_a_seed_in_two_reports_or_two_budgets_of_one_cell_are_refused(tmp_path: Path) -> None:
    first, again = write_runs(tmp_path / "a", FIRST_REPORT), write_runs(tmp_path / "b", FIRST_REPORT)
    with pytest.raises(UserInputError, match="cell first/dqn: seed 1 is in both"):
        write_summary({"twice": [first, again]}, tmp_path / "out")
    longer = write_runs(tmp_path / "c", {("first", "dqn"): [90.0]}, first_seed=4, episodes=5000)
    with pytest.raises(UserInputError, match=r"cell first/dqn: trained for \[3000\] episodes in .*, \[5000\] in"):
        write_summary({"mixed": [first, longer]}, tmp_path / "out")
    assert not (tmp_path / "out").exists()
    (tmp_path / "file").write_text("mine")
    with pytest.raises(UserInputError, match="is a file"):
        write_summary({"once": [first]}, tmp_path / "file")
    assert (tmp_path / "file").read_text() == "mine"


def test_summary_launcher_errors_name_the_bad_argument(tmp_path: Path) -> None:
    def run(*args: str) -> subprocess.CompletedProcess:
        command = [sys.executable, str(ROOT / "launch" / "summary.py"), *args, "--out", str(tmp_path / "out")]
        return subprocess.run(command, capture_output=True, text=True, timeout=120)

    missing = run("--set", "mine", str(tmp_path / "nowhere"))
    assert missing.returncode == 2 and missing.stderr.startswith("error: set 'mine':")
    assert "nowhere" in missing.stderr and len(missing.stderr.strip().splitlines()) == 1
    empty = run("--set", "mine")
    assert empty.returncode == 2 and "--set mine needs at least one report" in empty.stderr
    # a good run of the console script is in the wheel check (.ci/wheel-check)


@pytest.mark.parametrize("rate", ["nan", "-1", "250", "ninety", "inf"])
def test_a_meaningless_success_rate_is_refused_with_its_line_not_its_text(rate: str, tmp_path: Path) -> None:
    folder = write_runs(tmp_path / "a", FIRST_REPORT)
    rows = (folder / "runs.csv").read_text().splitlines()
    rows[1] = rows[1].replace(",100.0,", f",{rate},")  # seed 1 of DQN
    (folder / "runs.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(UserInputError, match=r"runs\.csv") as error:
        write_summary({"bad": [folder]}, tmp_path / "out")
    assert str(error.value).endswith("(line 2: sr is not a number in 0-100)")


@pytest.mark.parametrize(
    ("world", "seed", "why"),
    [
        ("\x1b[2Jfirst", "1", "line 2: world is not a name of lower-case letters, digits and _"),
        ("first", "1.5", "line 2: seed is not a whole number in 0-2147483648"),
        ("first", "", "line 2: seed is not a whole number in 0-2147483648"),
    ],
)
def test_a_bad_name_or_seed_is_refused_without_echoing_it(world: str, seed: str, why: str, tmp_path: Path) -> None:
    folder = tmp_path / "a"
    folder.mkdir()
    (folder / "runs.csv").write_text(",".join(RUNS_CSV_FIELDS) + f"\n{world},dqn,{seed},3000,100.0,15.0\n")
    with pytest.raises(UserInputError) as error:
        write_summary({"bad": [folder]}, tmp_path / "out")
    assert str(error.value).endswith(f"({why})") and "\x1b" not in str(error.value)


def test_a_runs_csv_that_is_a_link_or_not_text_is_refused(tmp_path: Path) -> None:
    real = write_runs(tmp_path / "a", FIRST_REPORT) / "runs.csv"
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "runs.csv").symlink_to(real)
    with pytest.raises(UserInputError, match=r"runs\.csv' is a link \(expected a regular file\)$"):
        write_summary({"link": [tmp_path / "b"]}, tmp_path / "out")
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "runs.csv").write_bytes(b"world,algo\n\xff\xfe\n")
    with pytest.raises(UserInputError, match=r"runs\.csv' is not UTF-8 text \(invalid start byte at byte 11\)$"):
        write_summary({"binary": [tmp_path / "c"]}, tmp_path / "out")
    assert not (tmp_path / "out").exists()
