"""The paper's building blocks, one equation per function: filters (18), RBF network (10)-(12), (25),
observers (31), force loop (41)-(45), hybrid structure (14), (45), saturation (9) and ADS (26)-(27).
"""
