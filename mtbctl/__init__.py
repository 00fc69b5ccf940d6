"""mtbctl: control engineering and active damping of magnetic track brakes.

The distribution ``mtbctl`` ships the packages ``plant`` (the coupled plant and its
analyses), ``envs`` (gymnasium environments), ``controllers`` (designs, RL, export) and
``mtbctl`` (this command line and the report layer).
"""

__version__ = "0.1.0"
"""Version of the distribution (the one source: pyproject.toml reads it from here)."""

__all__ = ["__version__"]
