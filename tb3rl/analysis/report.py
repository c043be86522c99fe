"""``write_report``: every table and figure of a run set, each file written once, joined in report.md."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tb3rl.analysis.failures import FAILURES_FIGURE, write_failures
from tb3rl.analysis.figures import (
    plot_learning_curves,
    plot_performance_profiles,
    plot_success_along_training,
    plot_trajectories_grid,
)
from tb3rl.analysis.runs import Run, Section, find_runs, run_scores
from tb3rl.analysis.tables import (
    aggregate_statistics,
    cell_values,
    compare_algorithms,
    compare_run_sets,
    load_baseline,
    summarise,
    write_aggregate,
    write_comparison,
    write_evaluations,
    write_improvement_comparison,
    write_runs_csv,
    write_tables,
)
from tb3rl.analysis.variants import has_variants, variant_rows, write_variants


def baseline_section(
    rows: list[dict[str, Any]], aggregate_rows: list[dict[str, Any]], baseline: list[Path], out_dir: Path
) -> Section:
    """The comparison with another run set: each cell's SR (comparison.md) and whether DDQN beats DQN
    in each set (improvement.md)."""
    baseline_cells, scores = load_baseline(baseline)
    comparison = write_comparison(compare_run_sets(cell_values(rows), baseline_cells), out_dir)
    improvement = write_improvement_comparison(aggregate_rows, aggregate_statistics(scores), out_dir)
    markdown = (
        f"{comparison.markdown}\nDoes DDQN beat DQN, here and in the baseline (95 % stratified bootstrap "
        f"intervals):\n\n{improvement.markdown}"
    )
    return Section(markdown, comparison.files + improvement.files)


def _figures(runs: list[Run], out_dir: Path) -> tuple[str, list[Path]]:
    """Figures 4-5 and the success rate along training: the report's figures section and the files."""
    figures = [
        plot_learning_curves(runs, out_dir / "figure4_learning_curves.png"),
        plot_trajectories_grid(runs, out_dir / "figure5_trajectories.png"),
    ]
    markdown = "![Figure 4](figure4_learning_curves.png)\n\n![Figure 5](figure5_trajectories.png)\n"
    along = plot_success_along_training(runs, out_dir / "success_along_training.png")
    if along is not None:
        figures.append(along)
        markdown += "\n![Test-protocol success rate along training](success_along_training.png)\n"
    return markdown, figures


def write_report(paths: list[Path], out_dir: Path, baseline: list[Path] | None = None) -> dict[str, Any]:
    """Table 1, runs.csv, the DDQN-DQN statements, the other tables and the figures, each file written
    once; with ``baseline`` (other run folders or a published runs.csv) each cell against the baseline's."""
    runs = find_runs(paths)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows, scores = summarise(runs), run_scores(runs)
    aggregate_rows = aggregate_statistics(scores)
    statements = compare_algorithms(rows, runs)
    versus = "\n".join(statements) if statements else "No world has both algorithms with matching seeds."
    profiles = plot_performance_profiles(runs, out_dir / "performance_profiles.png")
    aggregate = write_aggregate(aggregate_rows, out_dir).followed_by(
        "![Performance profiles](performance_profiles.png)"
    )
    failures = write_failures(runs, out_dir)
    variants = write_variants(variant_rows(runs, scores), out_dir) if has_variants(runs) else None
    comparison = baseline_section(rows, aggregate_rows, baseline, out_dir) if baseline else None
    sections = [
        ("Table 1", write_tables(rows, out_dir)),
        ("DDQN versus DQN", Section(versus + "\n", ())),
        ("Other evaluations of the final networks", write_evaluations(runs, out_dir)),
        ("Where the failing trials end", failures and failures.followed_by(f"![Failures]({FAILURES_FIGURE})")),
        ("Aggregate statistics", aggregate),
        ("Variants against DQN and DDQN", variants),
        (f"Against the baseline ({', '.join(str(p) for p in baseline or [])})", comparison),
    ]
    figures_markdown, figures = _figures(runs, out_dir)
    shown = [(title, section) for title, section in sections if section is not None]
    report = out_dir / "report.md"
    report.write_text(
        f"# tb3rl reproduction of Table 1 and Figures 4-5\n\n{len(runs)} runs from: "
        f"{', '.join(str(p) for p in paths)}\n\n"
        + "\n".join(f"## {title}\n\n{section.markdown}" for title, section in shown)
        + f"\n## Figures\n\n{figures_markdown}"
    )
    files = [report, write_runs_csv(runs, out_dir), profiles, *figures]
    return {
        "runs": len(runs),
        "rows": rows,
        "statements": statements,
        "files": files + [path for _, section in shown for path in section.files],
        "comparison": comparison.markdown if comparison else "",
    }
