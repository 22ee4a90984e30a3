# In-process, one env: for debugging.
backend: serial
num_workers: 1
num_slots: 64
episodes_per_member: 1
ray_address: null
ray_connect_timeout_s: 30
