# The command-line tools (stabilize, evaluate, sync, import, lens): nothing is written beside the user's files but
# what they ask for: no run folder, no copy of the config (.hydra/), no log file (messages go to the console;
# Hydra's own lines, e.g. a launcher starting a batch's jobs, still show).
defaults:
  - default
  - override job_logging: none
output_subdir: null
run:
  dir: .
