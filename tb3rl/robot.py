"""TurtleBot3 Burger constants (ROBOTIS specification; paper-facts section 4) and the paper's actions."""

from __future__ import annotations

import math

WHEEL_SEPARATION = 0.160  # m, ROBOTIS burger.urdf
WHEEL_RADIUS = 0.033  # m
BODY_RADIUS = 0.105  # m, the usual circle approximation of the costmap footprint
MAX_WHEEL_ACCELERATION = 1.0  # m/s^2 at the wheel surface, Gazebo diff-drive plugin default

LIDAR_MOUNT_OFFSET = -0.032  # m along the heading: the LDS-01 sits behind the wheel axle
LIDAR_RANGE_MIN = 0.12  # m, LDS-01
LIDAR_RANGE_MAX = 3.5  # m, LDS-01
LIDAR_NOISE_STD = 0.01  # m, Gaussian noise of the Gazebo sensor model
NUM_BEAMS = 24  # the paper's 24 samples


def beam_angles(num_beams: int = NUM_BEAMS) -> list[float]:
    """Beam directions relative to the heading: Gazebo spaces n samples as i * 2pi / (n - 1).

    So the first and last beams both face forward (paper-facts section 4).
    """
    return [i * 2 * math.pi / (num_beams - 1) for i in range(num_beams)]


LINEAR_VELOCITY = 0.15  # m/s, fixed forward speed (paper)
MAX_LINEAR_VELOCITY = 0.22  # m/s, the Burger's limit (ROBOTIS specification)
ANGULAR_VELOCITIES = (-1.5, -0.75, 0.0, 0.75, 1.5)  # rad/s for actions 0..4 (paper Table "actions")
CONTROL_DT = 0.2  # s, one step waits for the next 5 Hz LDS scan
PHYSICS_SUBSTEPS = 10  # physics steps per control step (20 ms each)
