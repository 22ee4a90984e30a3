# Free evolution: factor 1, the body goes wherever the return leads.
name: free
params: {}
