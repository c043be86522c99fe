"""Train and evaluate: ``python launch/run.py algo=ddqn world=third seed=1..5 multirun``.

The program is ``tb3rl.apps.train`` (also the ``tb3rl-train`` console script).
"""

from tb3rl.apps import train

if __name__ == "__main__":
    train()
