# @package env
# The paper's text: goal within 0.25 m, collision when any reading is below 0.12 m: the schema's
# defaults (tb3rl/envs/config.py, EnvConfig), nothing to change.
