"""A simulated TurtleBot3 on the ROS 2 wire: ``python launch/sim_robot.py world=first``.

The program is ``tb3rl.apps.sim_robot`` (also the ``tb3rl-sim-robot`` console script).
"""

from tb3rl.apps import sim_robot

if __name__ == "__main__":
    sim_robot()
