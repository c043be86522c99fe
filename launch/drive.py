"""Drive a TurtleBot3 with a trained policy over ROS 2: ``python launch/drive.py checkpoint=<ckpt> goal=[1,0]``.

The program is ``tb3rl.apps.drive`` (also the ``tb3rl-drive`` console script).
"""

from tb3rl.apps import drive

if __name__ == "__main__":
    drive()
