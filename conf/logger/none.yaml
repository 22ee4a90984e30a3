# Only metrics.jsonl (needed to resume and report); no CSV, wandb or progress bar.
csv: false
progress_bar: false
wandb:
  enabled: false
