"""Swarm optimizers with a scipy-style interface (placeholder until the optimizers land)."""


class OptimizeResult(dict):
    pass


def minimize(*args, **kwargs):
    raise NotImplementedError("the swarm optimizers are not built yet")


def lambda_schedule(*args, **kwargs):
    raise NotImplementedError("the swarm optimizers are not built yet")
