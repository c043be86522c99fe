# @package world
# A world from any YAML file, read when the run starts: `world=path/to/mine.yaml` on the command line
# is the launchers' shorthand for `world=file world.path=/absolute/path/to/mine.yaml`. The format is
# that of the other files in this folder (tb3rl/worlds.py parses and checks it).
path: ???
