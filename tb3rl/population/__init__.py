"""The trainer: a run, or the seeds of a sweep, trained in one process in lockstep (a run alone is a
population of one), the members updated by one learner (tb3rl.population.learner).

Every member stays an independent run (its own random streams, replay rows, epsilon, targets,
budget and run folder); the members only share the arithmetic. ``train_population`` is the
entry point; ``hydra_plugins/tb3rl_population`` groups a sweep's jobs into populations.
"""

from tb3rl.population.trainer import population_key, train_population

__all__ = ["population_key", "train_population"]
