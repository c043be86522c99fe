"""Evaluate a saved agent: ``python launch/evaluate.py checkpoint=<run>/checkpoint.pt world=third``.

The program is ``tb3rl.apps.evaluate`` (also the ``tb3rl-evaluate`` console script).
"""

from tb3rl.apps import evaluate

if __name__ == "__main__":
    evaluate()
