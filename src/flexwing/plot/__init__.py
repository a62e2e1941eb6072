"""flexwing.plot: matplotlib figures in one style (``flexwing.plot.style``): mode shapes
(``plot_mode_shapes``) and the static deformed shape (``plot_static``)."""

from flexwing.plot.modes import plot_mode_shapes
from flexwing.plot.static import plot_static

__all__ = ["plot_mode_shapes", "plot_static"]
