"""A checkpoint's greedy policy for a robot: ``python launch/export.py checkpoint=<run>/checkpoint.pt format=onnx``.

The program is ``tb3rl.apps.export`` (also the ``tb3rl-export`` console script).
"""

from tb3rl.apps import export

if __name__ == "__main__":
    export()
