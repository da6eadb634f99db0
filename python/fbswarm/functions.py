"""Built-in test functions of the paper's Table 2 (placeholder until the optimizers land)."""
