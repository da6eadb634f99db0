"""Built-in test functions of the paper's Table 2, evaluated in Rust.

Each is usable as ``fun`` in :func:`fbswarm.minimize` (no Python call per evaluation) and is
callable on numpy arrays: a 1-D point gives a float, an ``(..., D)`` array gives one value per
row. ``f.range`` is the paper's search range in each coordinate and ``f.bounds(D)`` the box.

========== ========================================== ============== =====
name       f(x)                                       range          f_min
========== ========================================== ============== =====
sphere     sum x_i^2                                  [-100, 100]^D  0
rastrigin  sum [x_i^2 - 10 cos(2 pi x_i) + 10]        [-10, 10]^D    0
griewank   sum x_i^2 / 4000 - prod cos(x_i/sqrt i) + 1 [-50, 50]^D   0
schwefel222 sum |x_i| + prod |x_i|                    [-10, 10]^D    0
========== ========================================== ============== =====
"""

from __future__ import annotations

from fbswarm._core import TestFunction

sphere = TestFunction("sphere")
rastrigin = TestFunction("rastrigin")
griewank = TestFunction("griewank")
schwefel222 = TestFunction("schwefel222")

#: The four functions in the paper's order (f1..f4).
ALL = (sphere, rastrigin, griewank, schwefel222)

__all__ = ["ALL", "TestFunction", "griewank", "rastrigin", "schwefel222", "sphere"]
