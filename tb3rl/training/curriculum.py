"""A curriculum (``curriculum.worlds``, ``+experiment=robotis_curriculum``): one agent trained on worlds in turn.

Each stage is an ordinary run folder, ``<run_dir>/stage<k>_<world>``, with its own budget
(``curriculum.episodes[k]``), logs, test protocol in its world and results, so the report reads it as any run.
From the second stage on, a member's agent starts from its previous stage's final checkpoint
(``train.start_from``): networks, targets, Adam's moments and step, epsilon (its decay goes on) and the
agent's random stream carry over. The replay buffer starts empty (the last world's rows are not this
world's) unless ``curriculum.carry_replay``; episodes, frames and logs count from zero in each stage.

Promotion is after each stage's fixed budget: a population's members go through the stages together,
each stage starting once all of them finished the last. After an episode budget a member finishes at its
own frame count, so members carry different update counts into the next stage; those train in separate
populations (a stacked optimiser shares Adam's step), one after another. A frame budget
(``curriculum.frames``) ends them all at one count: they stay one stacked population. Either way a
member's numbers never depend on its mates.
``train.stop_at_success_rate`` ends a member's stage early once its periodic test protocol passes: promotion
by threshold, per member, with the same rule.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict

from tb3rl.population.trainer import train_population
from tb3rl.training.lifecycle import CHECKPOINT_NAME, check_budget
from tb3rl.training.run_folder import write_json_atomic

SUMMARY_NAME = "curriculum.json"


def train_runs(cfgs: list[DictConfig], hydra_files: list[dict[str, str]] | None = None) -> list[dict[str, Any]]:
    """Train the jobs of one population: their stages in turn where the config names a curriculum."""
    if not cfgs[0].curriculum.worlds:
        return train_population(cfgs, hydra_files)
    for cfg in cfgs:
        check_budget(cfg)  # the curriculum's own keys too, before any stage's folder is named
    stages = [stage_configs(cfg) for cfg in cfgs]
    results: list[list[dict[str, Any]]] = []
    for k in range(len(stages[0])):
        results.append(train_population([member[k] for member in stages], hydra_files))
    for p, cfg in enumerate(cfgs):
        worlds = cfg.curriculum.worlds
        summary = [{"stage": k + 1, "world": worlds[k], **stage[p]} for k, stage in enumerate(results)]
        write_json_atomic(Path(cfg.run_dir) / SUMMARY_NAME, {"stages": summary})
    return [{**results[-1][p], "stages": len(results)} for p in range(len(cfgs))]


def stage_configs(cfg: DictConfig) -> list[DictConfig]:
    """A curriculum job's run config for each stage: its world, budget and folder, and from the second
    stage on the previous stage's final checkpoint as ``train.start_from``."""
    curriculum, top = cfg.curriculum, Path(cfg.run_dir)
    stages, previous = [], cfg.train.start_from
    for k, world in enumerate(curriculum.worlds):
        stage = cfg.copy()
        folder = top / f"stage{k + 1}_{Path(world).stem}"
        with open_dict(stage):
            stage.world = OmegaConf.create({"path": world})  # tb3rl.worlds.world_from_config loads it
            stage.run_dir = str(folder)
            stage.train.start_from = previous
            if curriculum.frames is not None:
                stage.train.frames, stage.train.episodes = curriculum.frames[k], None
            if curriculum.episodes is not None:
                stage.train.episodes = curriculum.episodes[k]
        stages.append(stage)
        previous = str(folder / CHECKPOINT_NAME)
    return stages
