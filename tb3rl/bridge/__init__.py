"""A trained policy on a TurtleBot3 over ROS 2: the pure robot-side core (core), the ROS 2 messages and DDS
transport (messages, dds: the ``robot`` extra, cyclonedds), the simulated robot on the same wire (sim_robot),
and MCAP recording and replay (recording: rosbags)."""
