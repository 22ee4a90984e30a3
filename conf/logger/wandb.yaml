# metrics.jsonl + metrics.csv in the run directory, and a wandb run (offline: `wandb sync` later).
csv: true
progress_bar: true
wandb:
  enabled: true
  mode: offline
  project: morph_rl
  entity: null
  group: null   # null: the sweep's directory name for multiruns
