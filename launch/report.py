"""Table 1 and Figures 4-5 from run folders: ``python launch/report.py <sweep folder> [--out DIR]``.

The program is ``tb3rl.apps.report`` (also the ``tb3rl-report`` console script).
"""

from tb3rl.apps import report

if __name__ == "__main__":
    report()
