"""A name, path or link read from a file is data: it never says where we write, and errors never quote it.

Each case is what an attacker who sends a run folder (or a world file) would try; every one of them
wrote outside the folder, followed a link or echoed a file's lines before the fix.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import torch

import tb3rl
from tb3rl.files import UnsafePathError, open_for_writing, refuse_links
from tb3rl.training.checkpoint import check_compatible, load_checkpoint
from tb3rl.training.run_folder import RunLogHandler

from .helpers import TINY_RUN, compose_run
from .test_pipeline import run_launcher

SECRET = "root:$6$pWn3d$Zq9:20228:0:99999:7:::"  # a line of the kind /etc/shadow holds


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every regular file's bytes (run.log apart: one appended line is the one change allowed)."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink() and p.name != "run.log"
    }


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny run trained by the real launcher (its folder holds .hydra/, run.log, a checkpoint)."""
    folder = tmp_path_factory.mktemp("finished") / "run"
    result = run_launcher([*TINY_RUN, f"hydra.run.dir={folder}"], cwd=folder.parent)
    assert result.returncode == 0, result.stderr[-2000:]
    return folder


def _copy(run: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "sent"
    shutil.copytree(run, copy, symlinks=True)
    return copy


def test_hydra_files_named_in_a_checkpoint_are_never_written(finished_run: Path, tmp_path: Path) -> None:
    run = _copy(finished_run, tmp_path)
    (run / "results.json").unlink()  # a run to continue
    path = run / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    names = ["../../PWNED.txt", "/tmp/tb3rl-PWNED-absolute.txt", "config.yaml", "../.bashrc"]
    state["hydra_files"] = dict.fromkeys(names, "echo pwned\n")
    torch.save(state, path)
    before = _snapshot(run)
    result = run_launcher([*TINY_RUN, "algo=dqn", "resume=true", f"hydra.run.dir={run}"], cwd=tmp_path)
    assert result.returncode != 0
    assert result.stderr.strip().splitlines()[-1].startswith("error: checkpoint"), result.stderr[-2000:]
    assert not (tmp_path.parent / "PWNED.txt").exists() and not Path("/tmp/tb3rl-PWNED-absolute.txt").exists()
    assert _snapshot(run) == before  # the refused job's saved config included


def test_a_refused_finished_run_keeps_its_saved_config(finished_run: Path, tmp_path: Path) -> None:
    run = _copy(finished_run, tmp_path)
    before = _snapshot(run)
    result = run_launcher([*TINY_RUN, "train.frames=600", "resume=true", f"hydra.run.dir={run}"], cwd=tmp_path)
    assert result.returncode == 0 and "already finished" in result.stdout
    assert _snapshot(run) == before


def test_a_refused_resume_leaves_the_saved_config_as_it_was(finished_run: Path, tmp_path: Path) -> None:
    run = _copy(finished_run, tmp_path)
    (run / "results.json").unlink()  # as if killed after its last checkpoint
    before = {p.name: p.read_text() for p in (run / ".hydra").glob("*.yaml")}
    refused = run_launcher([*TINY_RUN, "network=mlp3x256", "resume=true", f"hydra.run.dir={run}"], cwd=tmp_path)
    assert refused.returncode != 0 and "another configuration" in refused.stderr.splitlines()[-1]
    assert {p.name: p.read_text() for p in (run / ".hydra").glob("*.yaml")} == before


def _planted(tmp_path: Path, entry: str) -> tuple[Path, Path, Path]:
    """A run folder holding ``entry`` as a link to a file (or, for a folder's name, a folder) elsewhere."""
    run = tmp_path / "sent"
    (run if entry == ".hydra" else run / ".hydra").mkdir(parents=True)
    target_dir, target_file = tmp_path / "elsewhere", tmp_path / "bashrc"
    target_dir.mkdir()
    target_file.write_text("# the user's own file\n")
    (run / entry).symlink_to(target_dir if entry in ("csv", ".hydra", "evaluations") else target_file)
    return run, target_dir, target_file


def _untouched(run: Path, target_dir: Path, target_file: Path) -> None:
    assert target_file.read_text() == "# the user's own file\n"
    assert list(target_dir.iterdir()) == []
    assert not (run / "checkpoint.pt").exists()


@pytest.mark.parametrize("entry", ["run.log", ".hydra", ".hydra/config.yaml"])
def test_a_link_where_hydra_writes_is_refused_before_it_writes(tmp_path: Path, entry: str) -> None:
    run, target_dir, target_file = _planted(tmp_path, entry)
    result = run_launcher([*TINY_RUN, f"hydra.run.dir={run}"], cwd=tmp_path)
    assert result.returncode != 0
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and "link" in last and len(result.stderr.strip().splitlines()) == 1, last
    _untouched(run, target_dir, target_file)


@pytest.mark.parametrize(
    "entry", ["learning_curve.png", "csv", ".lock", "results.json.tmp", "evaluations", "timing.json"]
)
def test_a_link_where_tb3rl_writes_is_refused_and_its_target_untouched(tmp_path: Path, entry: str) -> None:
    from tb3rl.training.job import train_job

    run, target_dir, target_file = _planted(tmp_path, entry)
    with pytest.raises(UnsafePathError, match="link"):
        train_job(compose_run(TINY_RUN, run_dir=run))
    _untouched(run, target_dir, target_file)


def test_a_link_in_a_sweep_folder_is_refused_before_hydra_writes(tmp_path: Path) -> None:
    sweep, target = tmp_path / "sweep", tmp_path / "bashrc"
    sweep.mkdir()
    target.write_text("mine\n")
    (sweep / "multirun.yaml").symlink_to(target)
    result = run_launcher([*TINY_RUN, "seed=1..2", "multirun", f"hydra.sweep.dir={sweep}"], cwd=tmp_path)
    assert result.returncode == 2 and "link" in result.stderr
    assert target.read_text() == "mine\n"


@pytest.mark.parametrize("kind", ["a file", "under a file"])
def test_an_output_folder_that_is_a_file_is_one_line(tmp_path: Path, kind: str) -> None:
    (tmp_path / "f").write_text("x")
    folder = tmp_path / "f" if kind == "a file" else tmp_path / "f" / "run"
    result = run_launcher([*TINY_RUN, f"hydra.run.dir={folder}"], cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == f"error: hydra.run.dir: '{folder}' is {kind}; expected a folder"


def test_writes_never_follow_links_nor_block_on_a_fifo(tmp_path: Path) -> None:
    target = tmp_path / "target"
    target.write_text("keep")
    (tmp_path / "link").symlink_to(target)
    os.mkfifo(tmp_path / "fifo")
    for name in ("link", "fifo"):
        with pytest.raises(UnsafePathError, match="not a regular file"):
            open_for_writing(tmp_path / name, "a")
    assert target.read_text() == "keep"
    with pytest.raises(UnsafePathError, match="'fifo' is a link or a device"):
        refuse_links(tmp_path)


def test_hydras_job_log_never_writes_through_a_link(tmp_path: Path) -> None:
    target = tmp_path / "target"
    target.write_text("keep")
    (tmp_path / "run.log").symlink_to(target)
    handler = RunLogHandler(str(tmp_path / "run.log"))
    handler.emit(__import__("logging").makeLogRecord({"msg": "a line"}))
    handler.close()
    assert target.read_text() == "keep"


def _secret_world(tmp_path: Path) -> Path:
    secret = tmp_path / "shadow"
    secret.write_text(f"{SECRET}\ndaemon:*:20228:0:99999:7:::\n")
    link = tmp_path / "world.yaml"
    link.symlink_to(secret)
    return link


def test_a_world_error_never_quotes_a_file_that_is_not_a_world(tmp_path: Path) -> None:
    with pytest.raises(tb3rl.WorldError) as caught:
        tb3rl.make_env(str(_secret_world(tmp_path)))
    message = str(caught.value)
    assert "pWn3d" not in message and "daemon" not in message and "20228" not in message, message


@pytest.mark.parametrize(
    "text",
    [
        f"name: first\narena: {{x: [0, 1], y: [0, 1]}}\nstart: {{x: 0.5, y: 0.5}}\ngoal_region: {SECRET!r}\n",
        f"name: {SECRET!r}\n",
        f"- {SECRET!r}\n",
        f"name: x\n{SECRET!r}: [1\n",
        f"name: x\nobstacles: [{{kind: {SECRET!r}}}]\n",
    ],
)
def test_world_errors_describe_values_without_quoting_them(tmp_path: Path, text: str) -> None:
    path = tmp_path / "w.yaml"
    path.write_text(text)
    with pytest.raises(tb3rl.WorldError) as caught:
        tb3rl.load_world(path)
    assert "pWn3d" not in str(caught.value) and "\n" not in str(caught.value), str(caught.value)


def test_a_checkpoint_error_never_quotes_the_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(tb3rl.training.checkpoint.CheckpointError) as caught:
        check_compatible({"algo": {"name": SECRET}}, {"algo": {"name": "ddqn"}}, tmp_path / "c.pt")
    assert "pWn3d" not in str(caught.value) and "'ddqn'" in str(caught.value)
    path = tmp_path / "c.pt"
    path.write_bytes(SECRET.encode() * 10)
    with pytest.raises(tb3rl.training.checkpoint.CheckpointError) as caught:
        load_checkpoint(path)
    assert "pWn3d" not in str(caught.value) and "20228" not in str(caught.value)
    torch.save({"format": SECRET, "config": {}}, path)
    with pytest.raises(tb3rl.training.checkpoint.CheckpointError, match="is a foreign file") as caught:
        load_checkpoint(path)
    assert "pWn3d" not in str(caught.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name: x\nobstacles: " + "[" * 10_000 + "]" * 10_000 + "\n", "nests deeper than 16"),
        ("name: x\nobstacles: [" + ", ".join(["1"] * 300_000) + "]\n", "more than 100000 YAML nodes"),
    ],
    ids=["10000-nested", "900kB-list"],
)
def test_a_world_file_past_the_parse_bounds_is_refused_before_it_is_built(
    tmp_path: Path, text: str, message: str
) -> None:
    """Both were under the size limit and built first: a RecursionError, and 79 s and 1 GB."""
    path = tmp_path / "w.yaml"
    path.write_text(text)
    assert path.stat().st_size < 1 << 20  # under the size limit: the bounds are what refuses it
    with pytest.raises(tb3rl.WorldError, match=message):
        tb3rl.load_world(path)


def test_json_we_read_is_a_regular_file_and_errors_never_quote_it(tmp_path: Path) -> None:
    from tb3rl.errors import UserInputError
    from tb3rl.files import read_json

    (tmp_path / "ok.json").write_text('{"a": [1, 2]}')
    assert read_json(tmp_path / "ok.json") == {"a": [1, 2]}
    (tmp_path / "secret").write_text(SECRET)
    (tmp_path / "link.json").symlink_to(tmp_path / "secret")
    with pytest.raises(UnsafePathError, match=r"link\.json' is a link \(expected a regular file\)$"):
        read_json(tmp_path / "link.json")
    os.mkfifo(tmp_path / "fifo.json")
    with pytest.raises(UnsafePathError, match=r"fifo\.json' is not a regular file$"):
        read_json(tmp_path / "fifo.json")
    with pytest.raises(UserInputError, match=r"secret' is not JSON \(at line 1, column 1\)$") as caught:
        read_json(tmp_path / "secret")
    assert "pWn3d" not in str(caught.value)
    with pytest.raises(UserInputError, match=r"ok\.json' is over 4 bytes$"):
        read_json(tmp_path / "ok.json", limit=4)
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(UserInputError, match=r"deep\.json' nests too deep"):
        read_json(tmp_path / "deep.json")


def test_a_report_reads_no_run_through_a_link(finished_run: Path, tmp_path: Path) -> None:
    """results.json as a link, or a link anywhere in the run folder (its CSV scalars, trajectories and
    config are read too): the run is skipped with a warning naming it, and nothing is read through it."""
    from tb3rl.analysis.runs import find_runs

    run = _copy(finished_run, tmp_path)
    assert [r.path for r in find_runs([run])] == [run]
    (tmp_path / "results.json").write_bytes((run / "results.json").read_bytes())
    (run / "results.json").unlink()
    (run / "results.json").symlink_to(tmp_path / "results.json")
    with pytest.warns(UserWarning, match=r"results\.json' is a link"), pytest.raises(tb3rl.errors.UserInputError):
        find_runs([run])
    (run / "results.json").unlink()
    (run / "results.json").write_bytes((tmp_path / "results.json").read_bytes())
    (run / "trajectories.json").unlink(missing_ok=True)
    (run / "trajectories.json").symlink_to(tmp_path / "results.json")
    with pytest.warns(UserWarning, match=r"'trajectories\.json' is a link"), pytest.raises(tb3rl.errors.UserInputError):
        find_runs([run])


def test_a_runs_saved_files_are_checked_before_a_report_uses_them(finished_run: Path, tmp_path: Path) -> None:
    from tb3rl.analysis.runs import find_runs

    run = _copy(finished_run, tmp_path)
    (run / "trajectories.json").write_text("[[[0, 1], [2]]]")
    with pytest.raises(tb3rl.errors.UserInputError, match=r"trajectories\.json' is not \d+ trials' paths"):
        find_runs([run])[0].trajectories()
    (run / ".hydra" / "config.yaml").write_text("a: &x [1]\nb: *x\n")
    with pytest.raises(tb3rl.errors.UserInputError, match=r"config\.yaml' uses YAML aliases"):
        find_runs([run])[0].world()
    (run / ".hydra" / "config.yaml").write_text("- world\n- algo\n")
    with pytest.raises(tb3rl.errors.UserInputError, match=r"config\.yaml' is not a run's config"):
        find_runs([run])[0].world()
    (run / ".hydra" / "config.yaml").write_text(f"{SECRET}\n  [\n")
    with pytest.raises(tb3rl.errors.UserInputError, match=r"config\.yaml' is not valid YAML at line \d+") as caught:
        find_runs([run])[0].world()
    assert "pWn3d" not in str(caught.value)


def test_an_export_whose_policy_json_is_a_link_is_refused(tmp_path: Path) -> None:
    from tb3rl.bridge.policy import policy_from_export

    (tmp_path / "policy.onnx").write_bytes(b"")
    (tmp_path / "secret").write_text(SECRET)
    (tmp_path / "policy.json").symlink_to(tmp_path / "secret")
    with pytest.raises(
        tb3rl.errors.UserInputError, match=r"^export: '.*policy\.json' is a link \(expected a regular file\)$"
    ):
        policy_from_export(tmp_path)
