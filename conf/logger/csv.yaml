# metrics.jsonl + metrics.csv in the run directory only.
csv: true
progress_bar: true
wandb:
  enabled: false
