"""The training pipeline: the generation loop, its metrics, loggers, checkpoints and media."""
