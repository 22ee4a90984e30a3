# Small legs (Ha 2019): f = 1 + ln(A0 / A), A the total leg area, A0 = 979.2 px^2.
name: small
params: {}
