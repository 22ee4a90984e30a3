# Tall legs (Ha's code): f = 1 + ln(H / H0), H the shorter leg's height, H0 = 68 px.
name: tall
params: {}
