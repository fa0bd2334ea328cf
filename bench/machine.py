"""How fast this machine is right now, to read other bench figures against.

    python bench/machine.py [--repeat 5]

The machine this project is measured on is a shared VM whose speed has been seen to change by a
factor of four between days (a paper mission took 12 ms on 2026-12-14 and 58 ms on 2026-12-22
with the same code).  Absolute targets in docs/performance.md were set on the fast days, so
every sitting's figures are given beside this script's: the median over ``--repeat`` of

- a pure-Python loop of 10 million integer additions (interpreter speed: the Python between
  kernels, imports);
- a 1000x1000 float64 matrix product (memory and vector units);
- the load average at the start (other work on the two cores).

The loop's time was not recorded on the fast days; from 2026-12-22 on, each sitting records it.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np


def python_loop(n: int = 10_000_000) -> float:
    start = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    assert total == n * (n - 1) // 2
    return time.perf_counter() - start


def matmul(size: int = 1000) -> float:
    a = np.random.default_rng(0).random((size, size))
    start = time.perf_counter()
    a @ a
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    load = os.getloadavg()[0]
    loops = [python_loop() for _ in range(args.repeat)]
    products = [matmul() for _ in range(args.repeat)]
    print(f"load average    {load:.2f}")
    print(f"python loop     {statistics.median(loops):.3f} s (10M additions)")
    print(f"matmul 1000^2   {statistics.median(products) * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
