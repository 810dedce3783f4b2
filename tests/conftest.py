import os

# Benchmarks and tests pin BLAS to one thread: results are reproducible and the 2-core machine is not oversubscribed.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
