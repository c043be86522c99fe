"""A policy over a recorded bag, open loop: ``python launch/replay.py bag=<drive>/bag checkpoint=<run>/checkpoint.pt``.

The program is ``tb3rl.apps.replay`` (also the ``tb3rl-replay`` console script).
"""

from tb3rl.apps import replay

if __name__ == "__main__":
    replay()
