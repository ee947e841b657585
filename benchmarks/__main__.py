"""`python -m benchmarks [--quick]`: every benchmark, results.json, and the README's table.

The full run (``make bench``) takes a few minutes; ``--quick`` runs smaller sizes, prints them
and writes nothing.
"""

import json
import sys

from benchmarks import baselines, closed_loop, kernels, lattice, results

if __name__ == "__main__":
    quick = "--quick" in sys.argv
    baselines.warm_up()  # numba compiles (or loads its cache) before anything is timed
    kernels.main()
    problems = [
        closed_loop.rhombus(repeat=5 if quick else 20),
        closed_loop.monte_carlo(runs=1000 if quick else 10_000, repeat=1 if quick else 2),
        lattice.problem(sizes=(1000, 10_000) if quick else (1000, 10_000, 100_000)),
    ]
    if quick:
        print(json.dumps(problems, indent=1))
    else:
        path = results.write(problems)
        results.update_readme()
        print(results.readme_table(json.loads(path.read_text())))
        print(f"\nwrote {path} and the README's speed table")
