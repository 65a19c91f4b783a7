"""grav_design: Grasp Interaction Volumes for designing interfaces a hand can use while it holds a tool.

Units inside the library: metres and radians. Where a person types or reads a value
(CLI flags, JSON for humans, tables) it is millimetres and degrees, and the name says so
(``size_mm``, ``step_deg``).

The package import is light: heavy modules (open3d, plotly, cvxpy, dask) are imported only
by the functions that need them.
"""

__version__ = "0.1.0"

from grav_design.errors import GravError  # noqa: E402

__all__ = ["GravError", "__version__"]
