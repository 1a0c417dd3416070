"""impulse-sweep: the parametric study of impulse-based joint control (C. Yang), one command.

>>> from impulse_sweep import load_space, run, simulate_case
>>> space = load_space("configs/paper.yaml")
>>> run(space, "results/paper")
"""

from .api import load_space
from .config import ConfigError
from .runner import RunError, run
from .simulate import simulate_case

__all__ = ["ConfigError", "RunError", "load_space", "run", "simulate_case"]
__version__ = "0.1.0"
