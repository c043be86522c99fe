# Hydra's default job logging, with run.log written by tb3rl.training.run_folder.RunLogHandler:
# opened at the first record and never through a link planted in the run folder
version: 1
formatters:
  simple:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stdout
  file:
    class: tb3rl.training.run_folder.RunLogHandler
    formatter: simple
    filename: ${hydra.runtime.output_dir}/run.log  # tb3rl.training.run_folder.LOG_NAME, whatever hydra.job.name is
root:
  level: INFO
  handlers: [console, file]
disable_existing_loggers: false
