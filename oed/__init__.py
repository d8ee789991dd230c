"""oed: optimal excitation design for the inertial parameters of a grasped object."""

import os as _os

# Ipopt's linear algebra (MUMPS over CasADi's bundled OpenBLAS) works on small dense blocks,
# where BLAS threads cost more than they save (measured 10-20 % slower on 2 cores), and the
# campaign already runs one process per core. The library reads this when it loads, at the
# first solver; set OPENBLAS_NUM_THREADS yourself to override.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
