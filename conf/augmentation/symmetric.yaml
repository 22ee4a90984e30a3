# Symmetric legs (seed paper, Algorithm 1): f = 1 + ln(1 / (1 + rho * ||(v_l - v_r) / v_l||)).
name: symmetric
params:
  rho: 1.0  # sensitivity: larger punishes asymmetry harder
