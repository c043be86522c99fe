"""Published run sets side by side: ``python launch/summary.py --set NAME REPORT [REPORT ...] ... --out DIR``.

The program is ``tb3rl.apps.summary`` (also the ``tb3rl-summary`` console script).
"""

from tb3rl.apps import summary

if __name__ == "__main__":
    summary()
