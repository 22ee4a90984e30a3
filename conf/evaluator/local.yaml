# Persistent worker processes on all local cores, each keeping its envs between generations.
backend: local
num_workers: null   # null: every core this process may use
num_slots: 64       # walkers a worker steps together (one TorchRL env)
episodes_per_member: 1
ray_address: null
