# Persistent worker processes on all local cores, each keeping its envs between generations.
backend: local
num_workers: null   # null: every core this process may use
num_slots: 64       # at most this many walkers a worker steps together (one TorchRL env);
                    # each worker uses 3/4 of an even share and claims the rest as slots free
episodes_per_member: 1
ray_address: null
ray_connect_timeout_s: 30
