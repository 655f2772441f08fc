"""Test configuration shared by the unit tests and the notebooks run through nbmake.

The README's single test command is ``pytest``. It runs ``tests/`` and executes every notebook in
``notebooks/`` with nbmake. Notebook kernels inherit this process's environment, so setting
``IIDA_SMOKE=1`` here puts every notebook in smoke mode (export ``IIDA_SMOKE=0`` beforehand to
execute them at full scale instead).
"""

import os

os.environ.setdefault("IIDA_SMOKE", "1")
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("MPLBACKEND", "Agg")
# pytest-xdist runs two workers on the course's 2-core machines: one BLAS/OpenMP thread per
# process (and per notebook kernel, which inherits this) avoids oversubscription, which slows
# small-network training by an order of magnitude.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
