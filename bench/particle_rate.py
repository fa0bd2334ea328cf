"""Particle-steps per second of the particle prognosis, against a plain numpy Monte Carlo.

    python bench/particle_rate.py [SCENARIO] [--particles N] [--repeat R] [--full]

Takes the candidate plans (drives per tick) of the first replan of a paper-size mission
(scenarios/paper/s4_weighted.toml; ``--full``: fully observed, sensor range 20, so every node of
the map is a candidate) and times, best of R:

- ``prognoser.predict``: the whole particle prognosis of the replan (equal-weight particles, the
  noise draw, the compiled kernel, quantiles, CVaR, RUL distribution);
- ``kernel only``: the compiled Paris kernel ``ParisLaw.particle_predict``;
- ``numpy reference``: the same recursion in plain numpy with the same shared noise;
- ``numpy Monte Carlo``: the practical limit named in the issue — a plain numpy Monte Carlo of
  the recursion f <- f + K max(f, 0)^p2 + w over the (plans x particles) array, fresh normals
  every tick, every plan run to the longest horizon (the way one would write it).

A particle-step is one particle moved one tick along one plan (the numpy Monte Carlo's count
includes its padding ticks, which flatters it).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import missionsim
from missionsim.health import filter_kernels as loops
from missionsim.health import particle as particle_mod
from missionsim.health.particle import ParticlePrognoser, particle_predict_reference

ROOT = Path(__file__).resolve().parents[1]


def first_replan(scenario, particles: int):
    """The prognoser and the (drives, n_ticks) it was asked about at the first replan."""
    captured = {}
    original = ParticlePrognoser.predict

    def capture(self, drives, n_ticks):
        if not captured:
            captured.update(prognoser=self, drives=np.array(drives), n_ticks=np.array(n_ticks))
        return original(self, drives, n_ticks)

    ParticlePrognoser.predict = capture
    try:
        missionsim.run_mission(scenario.replace(**{"prognosis.method": "particle",
                                                   "prognosis.particles": particles}))
    finally:
        ParticlePrognoser.predict = original
    return captured["prognoser"], captured["drives"], captured["n_ticks"]


def best(fn, repeat: int) -> float:
    fn()  # warm-up (compilation, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios/paper/s4_weighted.toml"))
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--full", action="store_true", help="fully observed (sensor range 20)")
    args = ap.parse_args()
    sc = missionsim.load_scenario(args.scenario)
    if args.full:
        sc = sc.replace(**{"vehicle.sensor_range": max(sc.map.width, sc.map.height)})
    prog, drives, n_ticks = first_replan(sc, args.particles)
    model = prog.model
    n, horizon = drives.shape
    N = args.particles
    steps = int(n_ticks.sum()) * N
    rng = np.random.default_rng(0)
    start = prog.equal_weight_particles().copy()
    noise = np.sqrt(model.process_var) * rng.standard_normal((horizon, N))
    crit = model.critical
    sd = float(np.sqrt(model.process_var))
    p2 = model.p2

    def numpy_mc():
        f = np.repeat(start[None, :], n, axis=0)
        for t in range(horizon):
            f = f + drives[:, t:t + 1] * np.maximum(f, 0.0) ** p2 + sd * rng.standard_normal(f.shape)
        return f

    rows = [
        ("prognoser.predict", steps, best(lambda: prog.predict(drives, n_ticks), args.repeat)),
        ("kernel only", steps,
         best(lambda: loops.run_particle_predict(model.compiled_equations,
                                                 model.equation_parameters(), start, drives,
                                                 n_ticks.astype(np.int64), noise, crit,
                                                 float(model.floor)), args.repeat)),
        ("numpy reference", steps,
         best(lambda: particle_predict_reference(model, start, drives, n_ticks, noise, crit),
              max(2, args.repeat // 3))),
        ("numpy Monte Carlo", n * horizon * N, best(numpy_mc, max(2, args.repeat // 3))),
    ]
    limit = rows[-1][1] / rows[-1][2]
    print(f"scenario        {sc.name}{' (fully observed)' if args.full else ''}: first replan, "
          f"{n} plans, {int(n_ticks.min())}..{horizon} ticks, {N} particles, "
          f"{steps / 1e6:.1f}M particle-steps")
    for name, count, seconds in rows:
        rate = count / seconds
        print(f"{name:18s} {1000 * seconds:8.1f} ms  {rate / 1e6:8.1f} M particle-steps/s  "
              f"{rate / limit:6.2f} x numpy MC")
    assert particle_mod  # the module whose kernels are timed


if __name__ == "__main__":
    main()
