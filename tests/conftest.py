"""Suite-wide set-up: one BLAS thread (the control layer's matrices are tiny; threads
only cost, and the machine running the tests is shared). Set before numpy loads."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
