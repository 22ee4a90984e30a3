"""Population evaluation: the worker-side rollout and the serial / local / ray back-ends."""
