"""iida-lite: Implicit Identification for Dynamics Adaptation, as a course.

The package behind the notebooks. One module per concept of the paper:

* ``family``   -- environment families: named, bounded parameters e ~ P_E;
* ``ribbons``  -- the out-of-distribution split of every parameter range into 30 stripes;
* ``envs``     -- the simulated tasks (Slide Puck, Push Box, ...);
* ``context``  -- context-aware datasets of (s, a, s') transitions grouped by environment;
* ``datasets`` -- building (and caching) those datasets from simulation.
"""

__version__ = "0.1.0"

from iida_lite.notebook import NotebookConfig, notebook_setup  # noqa: E402

__all__ = ["NotebookConfig", "__version__", "notebook_setup"]
