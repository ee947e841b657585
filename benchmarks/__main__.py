"""`python -m benchmarks`: run every benchmark and print ratios against in-run baselines."""

from benchmarks import kernels

if __name__ == "__main__":
    kernels.main()
