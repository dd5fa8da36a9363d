"""The exact piecewise-affine engine.

Within a mode, ``dx/dt = A x + b`` is solved in closed form: the augmented state
``y = [x, 1]`` moves by ``exp(M h)``, the energy integrals and the window statistics by
exponentials of the quadratic products' generator. Guard crossings are located on that
solution and the consistent mode is selected after every event, all in one compiled
loop. Reading order for a newcomer:

- :mod:`~solvers.exact.engine`: the Python side, :func:`run_exact`. It fills the packed
  tables, calls the kernel, and answers what the kernel asks for (a mode, a reset map,
  more buffer room).
- :mod:`~solvers.exact.layout`: the tables' layout, declared once (named slots; ``dump``
  prints a filled table by name).
- :mod:`~solvers.exact.kernel`: the hot loop, from schedule edge to schedule edge.
  - :mod:`~solvers.exact.step`: propagation and energy integrals;
  - :mod:`~solvers.exact.scan` and :mod:`~solvers.exact.roots`: guard crossings;
  - :mod:`~solvers.exact.select`: mode selection after an event;
  - :mod:`~solvers.exact.stats`: window statistics;
  - :mod:`~solvers.exact.eig` and :mod:`~solvers.exact.kmath`: stiff stretches in eigen
    coordinates, and the small numerics (``expmv``);
  - :mod:`~solvers.exact.codes`: return and event codes, without numba.
- :mod:`~solvers.exact.aot`: the kernel compiled ahead of time, loaded without numba.

Examples
--------
>>> from solvers.exact import run_exact, kernel_run
>>> callable(run_exact)
True
"""
from .aot import kernel_run
from .engine import run_exact

__all__ = ["run_exact", "kernel_run"]
