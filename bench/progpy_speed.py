"""missionsim's vectorised prediction against NASA ProgPy's MonteCarlo predictor, on every
candidate plan of one replan of the rover (scenarios/rover/rover.toml), and the wall time of
a paper-size rover mission.

    MISSIONSIM_PLUGINS=missionsim_progpy python bench/progpy_speed.py [--particles N]
        [--progpy-plans K] [--repeat R]

1. Runs the rover mission with missionsim's particle filter (``prognosis.method =
   "particle"``), its battery starting at a charge of QB coulombs (default 450, where plans
   reach the end of discharge), and records the first replan's candidate plans (their per-tick drives and
   tick counts) and the filter's equally weighted particles.
2. missionsim: the particle filter's prediction of every plan at once (plans x particles,
   common random numbers), the median of R repeats.
3. ProgPy: ``progpy.predictors.MonteCarlo`` on the same particles (``n_samples`` = N), one
   ``predict`` per plan, under the same loads (the plan's per-tick mean current, dt =
   health.dt) to the plan's end or EOD, with ProgPy's own process noise (the model built with
   ``process_noise`` = fault.process_noise).  ProgPy simulates each sample in Python, so it is
   timed on K plans spread over the candidates (default 6) and its time for all plans is K's
   per-plan mean times their number (its cost is the same for every plan of a horizon: it is
   per sample and tick).
4. The event-time distributions of each of the K plans: a two-sample Kolmogorov-Smirnov test
   (scipy.stats.ks_2samp) of missionsim's first tick at EOD per particle against ProgPy's time
   of EOD / dt, a sample that does not reach EOD within the plan counted at the plan's end + 1.
5. The median wall time of the paper-size rover mission (rover.toml, its own EKF) over R
   missions after a warm-up.

Prints a table; docs/performance.md quotes it.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from scipy import stats

import missionsim

ROOT = Path(__file__).resolve().parents[1]


def first_replan(scenario):
    """The drives, tick counts and particles of the first replan of a particle mission."""
    from missionsim.health import particle

    seen = {}
    original = particle.StateParticles.predict

    def record(self, drives, n_ticks):
        if "drives" not in seen:
            seen.update(drives=np.array(drives), n_ticks=np.array(n_ticks),
                        particles=self.equal_weight_particles().copy(), filter=self)
        return original(self, drives, n_ticks)

    particle.StateParticles.predict = record
    try:
        missionsim.run_mission(scenario)
    finally:
        particle.StateParticles.predict = original
    return seen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--progpy-plans", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--charge", type=float, default=450.0,
                    help="the battery's initial charge qb (C): low enough that plans reach EOD")
    args = ap.parse_args()
    from missionsim_progpy.estimators import ProgPyPFPrognoser

    base = missionsim.load_scenario(ROOT / "scenarios/rover/rover.toml")
    sc = base.replace(**{"prognosis.method": "particle", "prognosis.particles": args.particles,
                         "fault.parameters.x0.qb": args.charge})
    rec = first_replan(sc)
    drives, n_ticks, start, pf = rec["drives"], rec["n_ticks"], rec["particles"], rec["filter"]
    model = pf.model
    n = drives.shape[0]
    print(f"initial charge {args.charge:g} C; one replan: {n} candidate plans of {int(n_ticks.min())}-{int(n_ticks.max())} ticks, "
          f"{args.particles} particles")

    # missionsim: every plan at once (the filter's own predict, from the same particles)
    pf._uniform, pf.particles = True, start
    pf.predict(drives, n_ticks)  # warm-up
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        ours = pf.predict(drives, n_ticks)
        times.append(time.perf_counter() - t0)
    t_ours = statistics.median(times)

    # ProgPy: MonteCarlo per plan on the same particles
    progpy_side = ProgPyPFPrognoser.__new__(ProgPyPFPrognoser)
    progpy_side.__init__(model, sc.replace(**{"prognosis.method": "progpy_pf",
                                               "prognosis.particles": args.particles}))
    from progpy.predictors import MonteCarlo
    from progpy.uncertain_data import UnweightedSamples

    pm = progpy_side.progpy
    state = UnweightedSamples([pm.StateContainer(dict(zip(model.states, row)))
                               for row in start.tolist()], _type=pm.StateContainer)
    mc = MonteCarlo(pm)
    picks = np.unique(np.linspace(0, n - 1, args.progpy_plans).round().astype(int))
    per_plan, rows = [], []
    for k in picks:
        ticks = int(n_ticks[k])
        currents = model.tick_inputs(drives[k, :ticks], model_dt(sc)).reshape(ticks, -1)
        t0 = time.perf_counter()
        _, first = progpy_side._predict_plan(mc, state, currents, ticks)
        per_plan.append(time.perf_counter() - t0)
        theirs = np.where(first < 0, ticks + 1, first)
        mine = np.where(ours.rul_samples[k] < 0, ticks + 1, ours.rul_samples[k])
        ks = stats.ks_2samp(mine, theirs)
        rows.append((k, ticks, float((mine <= ticks).mean()), float((theirs <= ticks).mean()),
                     float(np.median(mine)), float(np.median(theirs)), ks.statistic, ks.pvalue))
    t_progpy = float(np.mean(per_plan)) * n
    print(f"missionsim, all {n} plans: {t_ours * 1e3:.1f} ms (median of {args.repeat})")
    print(f"ProgPy MonteCarlo: {np.mean(per_plan):.2f} s per plan ({len(picks)} plans timed), "
          f"{t_progpy:.0f} s for all {n}")
    print(f"speed ratio: {t_progpy / t_ours:.0f}x")
    print("plan | ticks | EOD within plan (missionsim, ProgPy) | median event tick | KS D | p")
    for k, ticks, a, b, ma, mb, d, p in rows:
        print(f"{k} | {ticks} | {a:.3f}, {b:.3f} | {ma:.0f}, {mb:.0f} | {d:.3f} | {p:.3f}")

    # a paper-size rover mission, its own EKF
    for seed in (1, 2):
        missionsim.run_mission(base, seed=seed)
    walls = []
    for seed in range(args.repeat):
        t0 = time.perf_counter()
        result = missionsim.run_mission(base, seed=100 + seed)
        walls.append(time.perf_counter() - t0)
    q = np.percentile(walls, [25, 50, 75])
    print(f"rover mission (EKF, {result.summary['replans']} replans): median {q[1]:.2f} s "
          f"(quartiles {q[0]:.2f}-{q[2]:.2f}) over {args.repeat}")


def model_dt(scenario) -> float:
    return float(scenario.health.dt)


if __name__ == "__main__":
    main()
