"""`python -m benchmarks`: run every benchmark and print ratios against in-run baselines."""

import sys

from benchmarks import closed_loop, kernels

if __name__ == "__main__":
    quick = "--quick" in sys.argv
    kernels.main()
    closed_loop.rhombus()
    closed_loop.monte_carlo(runs=1000 if quick else 10000, reference_runs=3 if quick else 10)
    try:
        from benchmarks import lattice
    except ImportError as err:  # builders not available
        print(f"lattice benchmark skipped: {err}")
    else:
        lattice.main(quick=quick)
