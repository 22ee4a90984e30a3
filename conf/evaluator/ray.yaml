# Ray actors: on an existing cluster (ray_address, e.g. "auto" or "ray://host:10001"), or a
# local Ray started for the run when ray_address is null.
backend: ray
num_workers: null   # null: all local cores for a local Ray; the cluster's CPUs otherwise
num_slots: 64
episodes_per_member: 1
ray_address: null
ray_connect_timeout_s: 30   # an unreachable ray_address fails after this many seconds
