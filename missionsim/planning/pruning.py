"""The pruned replan: when a bound proves every plan feasible and the prediction is not scored,
only the winning plan is binned into ticks and predicted (docs/design.md, "Pruning the plans
that cannot win").

With ``w_prognosis = 0`` the ``weighted`` cost J = w_time T^ + w_terrain D^ does not read the
prediction, which then decides only feasibility (FVaR < critical and a censored RUL).  On a big
map nearly all of a replan's time goes to binning and predicting every (s', v) plan, each as
long as the rest of the mission (up to ~900,000 plan-ticks a replan at 1024 x 1024); most of
those plans cannot win.  So, after the field and the plans' times T, terrains D and tick counts
(:func:`~missionsim.planning.profiles.corner_plan_profiles`' first half), :meth:`Pruning.step`
bounds from above the EKF's alpha-quantile along *any* plan of at most the longest tick count
whose every tick holds at most the largest drive the cells can give (:func:`ekf_bound`; over
all speeds at once, else speed by speed: that speed's longest plan at its largest drive).  When
that bound stays below the critical fault, every plan is feasible, the winner follows from T, D
and W alone (:func:`~missionsim.planning.selection.choose`), and its plan alone is binned and
predicted: the same decision, the same numbers.  Otherwise every plan is binned and the general
path goes on.

It applies only where its proof holds (:meth:`Pruning.of`): the built-in ``weighted`` cost with
``w_prognosis = 0``, the ``ekf`` prognoser of the built-in Paris law (0.01 <= p2 <= 1,
p1 >= 0), the compiled corner-graph plans, and the point-value belief.  Any other component
takes the general path.
"""

from __future__ import annotations

import functools
import math
import sys
from typing import Any

import numba
import numpy as np

from missionsim import numba_cache
from missionsim.planning.fields.corner_dijkstra import CornerGraphPlans
from missionsim.planning.profiles import (
    PlanProfiles,
    _bin_range,
    _plan_times,
    bin_plans,
)
from missionsim.planning.selection import choose

numba_cache.install()  # before the first cached kernel: its cache follows its imports

#: Whether a planner whose components the proof covers takes the pruned replan (tests set it
#: False to run the general path)
ENABLED = True
#: The Paris exponents p2 the bound is proven for (:func:`growth_constant`)
P2_RANGE = (0.01, 1.0)
#: Relative slack of the bound against the critical fault and of the per-tick drive bound:
#: the proof is in exact arithmetic, the kernels round (docs/design.md)
MARGIN = 1e-6
#: A proof is also tried at a point this much above the replan's (mean, sd, drives, ticks) and
#: kept: a later replan it covers is proven without computing the bound (:meth:`Pruning._covered`)
COVER = 0.5
#: Replans to wait before trying to cover again after a covering proof failed
COVER_BACKOFF = 32
#: The compiled EKF's floors (:mod:`missionsim.health.paris_kernels`)
SD_FLOOR = 1e-12
INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
INV_SQRT2 = 1.0 / math.sqrt(2.0)
PHI_9 = math.exp(-40.5) * INV_SQRT_2PI * (1.0 + 1e-9)  # phi(9), rounded up


class Pruning:
    """The pruned replan of one planner whose components the proof covers (:meth:`of`).

    Keeps, across replans, the largest drive per second of any free cell of the belief at each
    speed (refreshed from the cells whose belief changed; a bound, so it never decreases), and
    counts
    the replans it proved (:attr:`proven`) and those it handed to the general path
    (:attr:`general`)."""

    def __init__(self, p2: float) -> None:
        self.p2 = p2
        self.growth = growth_constant(p2)
        #: the largest drive per second of a free cell seen so far, at each speed
        self.rate: np.ndarray | None = None
        self.proven = 0
        self.general = 0
        #: the last proof at a point above its replan's (:meth:`_covered`): (mean, var, k_first,
        #: k_rest, ticks, the model's constants), or None
        self.cover: tuple[float, float, float, float, int, tuple[float, ...]] | None = None
        self._cover_wait = 0
        #: the replans proven by :attr:`cover` without computing the bound
        self.covered = 0

    @classmethod
    def of(cls, planner: Any) -> Pruning | None:
        """The pruned replan of ``planner``, or None where its proof does not hold."""
        from missionsim.planning.costs import WeightedCost

        cost_fn, fault_model, prognoser = planner.cost_fn, planner.fault_model, planner.prognoser
        if not (ENABLED and type(cost_fn) is WeightedCost and cost_fn.w_prognosis == 0.0
                and isinstance(planner.strategy, CornerGraphPlans)
                and not planner.strategy.reference and planner.unseen_terrain == "belief"):
            return None
        # the built-in EKF and Paris law: their modules are loaded when they are the components
        ekf, paris = (sys.modules.get(f"missionsim.health.{m}") for m in ("ekf", "paris"))
        if (ekf is None or paris is None or type(prognoser) is not ekf.EKFPrognoser
                or type(fault_model) is not paris.ParisLaw):
            return None
        p2 = float(fault_model.p2)
        if not (P2_RANGE[0] <= p2 <= P2_RANGE[1] and fault_model.p1 >= 0.0
                and fault_model.process_var >= 0.0):
            return None
        return cls(p2)

    def step(self, planner: Any, s: tuple[float, float], nodes: np.ndarray, tr: Any,
             belief: Any, phase: float, partial: float) -> Any:
        """Steps 2 to 4 of ``planner``'s replan from s (a :class:`~missionsim.planning.step.
        Planner`, untyped here: step imports this module): the field and every plan's T, D, W
        and tick count; then, when :func:`ekf_bound` proves every plan feasible, the winner and its
        :class:`~missionsim.planning.step.Decision`, else every plan's profile (binned) for the
        general path."""
        planner._prediction = None
        f = planner.fields(s, nodes, tr, belief.terrain, belief.changed)
        strategy = planner.strategy
        assert isinstance(strategy, CornerGraphPlans) and f.changed is not None  # compiled
        graph = strategy.corner_map(f.cells)
        speeds, dt = planner.speeds, planner.dt
        phase, partial = float(phase), float(partial)
        T, D, n_ticks, horizon = _plan_times(f.dist, graph, speeds, f.targets, f.pieces, phase,
                                             dt, strategy.paths, np.int32(strategy.stamp))
        W = strategy.weights(f.dist, f.pieces, f.targets)
        self._see(f.cells, f.changed, speeds, planner.grid.obstacle)
        binning = (T, n_ticks, f.targets.size, f.targets, f.pieces.length, f.pieces.drive,
                   speeds, graph.drive_rate, strategy.paths.hops, phase, partial, dt)
        scored = np.flatnonzero(np.isfinite(T))
        if scored.size == 0 or not self._proves(planner, n_ticks, f.pieces, phase, partial):
            self.general += 1
            if planner.fused is not None:  # the fast path's one call, on this field
                return planner._fused_step(s, nodes, tr, belief, phase, partial, f)
            return PlanProfiles(T, D, W, n_ticks, bin_plans(horizon, *binning))
        self.proven += 1
        if scored.size < T.size:  # some s' cannot reach the goal on the belief
            T, D, W = T[scored], D[scored], W[scored]
        # every pair is feasible and P is weighted 0: J and the winner do not read P
        win, first, J, n_feasible, mode = choose(
            T, D, W, np.zeros(T.size), np.ones(T.size, dtype=bool), planner.cost_fn,
            planner.when_infeasible, None, speeds, scored, nodes.shape[0], phase, dt)
        p = int(scored[win])
        prognoser = planner.prognoser
        pred = prognoser.predict(_bin_one(p, binning), n_ticks[p:p + 1])
        planner._prediction = functools.partial(
            _every_prediction, prognoser, float(prognoser.mean), float(prognoser.var), horizon,
            binning, scored)
        return planner.decision(s, nodes, scored, win, first, J, n_feasible, mode, T, D, pred, 0,
                                phase)

    def _see(self, cells: Any, changed: np.ndarray, speeds: np.ndarray, obstacle: float) -> None:
        """Raise :attr:`rate` to the largest drive per second of the changed free cells at each
        speed (a cell at or above the obstacle threshold carries no edge; NaN poisons it)."""
        if self.rate is None:
            self.rate = np.zeros(speeds.size)
        if changed.size:
            _free_rate(cells.terrain, cells.drive_rate, changed, speeds, float(obstacle),
                       self.rate)

    def _proves(self, planner: Any, n_ticks: np.ndarray, pieces: Any, phase: float,
                partial: float) -> bool:
        """Whether, at every speed, :func:`ekf_bound` of that speed's longest plan at its
        largest drive stays below the critical fault: then every plan is feasible."""
        assert self.rate is not None
        speeds, dt = planner.speeds, planner.dt
        rates = np.maximum(self.rate, _first_rate(pieces.length, pieces.drive, speeds))
        longest = n_ticks.reshape(speeds.size, -1).max(axis=1)  # unscored pairs have 0 ticks
        if not (np.all(np.isfinite(rates)) and partial >= 0.0):  # (NaN, too)
            return False
        prognoser, model = planner.prognoser, planner.fault_model
        critical = float(model.critical)
        mean, var = float(prognoser.mean), float(prognoser.var)
        constants = (float(model.process_var), float(model.floor), float(prognoser.z_alpha),
                     self.p2, self.growth, critical)

        def proves(m: float, v: float, k_first: float, k_rest: float, ticks: int) -> bool:
            bound = ekf_bound(m, v, k_first, k_rest, ticks, *constants[:5])
            return bound + MARGIN * abs(bound) < critical

        def below(rate: float, ticks: int) -> bool:
            k_first = (partial + rate * max(dt - phase, 0.0)) * (1.0 + MARGIN)
            k_rest = rate * dt * (1.0 + MARGIN)
            if self._covered(mean, var, k_first, k_rest, ticks, constants):
                self.covered += 1
                return True
            if not proves(mean, var, k_first, k_rest, ticks):
                return False
            self._try_cover(proves, mean, var, k_first, k_rest, ticks, constants)
            return True

        # the largest rate over the longest plan bounds every speed at once; else speed by speed
        # (a speed without plans has 0 ticks)
        return below(float(rates.max()), int(longest.max())) or all(
            below(rate, ticks) for rate, ticks in zip(rates.tolist(), longest.tolist()) if ticks)

    def _covered(self, mean: float, var: float, k_first: float, k_rest: float, ticks: int,
                 constants: tuple[float, ...]) -> bool:
        """Whether the kept proof :attr:`cover` covers this point: the same model constants
        and every argument of :func:`ekf_bound` at most the cover's (the bound is
        non-decreasing in each: docs/design.md)."""
        c = self.cover
        return (c is not None and c[5] == constants and mean <= c[0] and var <= c[1]
                and k_first <= c[2] and k_rest <= c[3] and ticks <= c[4])

    def _try_cover(self, proves: Any, mean: float, var: float, k_first: float, k_rest: float,
                   ticks: int, constants: tuple[float, ...]) -> None:
        """After a proof at this point, try one at a point :data:`COVER` above it (the mean by
        COVER (|mean| + sd), the sd, the drives and the ticks by the factor 1 + COVER) and keep
        it when it holds; after a failure wait :data:`COVER_BACKOFF` replans."""
        if self._cover_wait > 0:
            self._cover_wait -= 1
            return
        up = 1.0 + COVER
        sd = math.sqrt(max(var, 0.0))
        point = (mean + COVER * (abs(mean) + sd), var * up * up, k_first * up, k_rest * up,
                 int(math.ceil(ticks * up)))
        if proves(*point):
            self.cover = (*point, constants)
        else:
            self._cover_wait = COVER_BACKOFF


@numba.njit(cache=True)
def _free_rate(terrain, drive_rate, cells, speeds, obstacle, top):  # pragma: no cover - compiled
    """top[s] = max(top[s], the largest drive per second drive_rate[s, c] * speeds[s] of the
    ``cells`` below the obstacle threshold (NaN terrain counts as free)), NaN once one is."""
    for c in cells:
        if terrain[c] >= obstacle:
            continue
        for s in range(speeds.size):
            r = drive_rate[s, c] * speeds[s]
            top[s] = r if (r != r or r > top[s]) else top[s]


@numba.njit(cache=True)
def _first_rate(length, drive, speeds):  # pragma: no cover - compiled
    """The largest drive per second, at each speed, of the pieces (``length`` (n, m), ``drive``
    (S, n, m)) of the segments s -> s' (0 without pieces; NaN when one is NaN)."""
    top = np.zeros(speeds.size)
    for s in range(drive.shape[0]):
        for c in range(length.shape[0]):
            for m in range(length.shape[1]):
                if length[c, m] > 0.0:
                    r = drive[s, c, m] * speeds[s] / length[c, m]
                    top[s] = r if (r != r or r > top[s]) else top[s]
    return top


def _bin_one(p: int, binning: tuple) -> np.ndarray:
    """Plan p's drive binned into its ticks, (1, n_ticks[p]): the numbers of its row in
    :func:`~missionsim.planning.profiles.bin_plans`, binned alone (the arguments cut to its speed and candidate)."""
    T, n_ticks, n, targets, length, drive, speeds, drive_rate, hops, phase, partial, dt = binning
    s, c = divmod(p, n)
    row = np.zeros((1, int(n_ticks[p])))
    _bin_range(row, T[p:p + 1], n_ticks[p:p + 1], 1, targets[c:c + 1], length[c:c + 1],
               drive[s:s + 1, c:c + 1], speeds[s:s + 1], drive_rate[s:s + 1], hops[s:s + 1],
               phase, partial, dt, np.int64(0), np.int64(1))
    return row


def _every_prediction(prognoser: Any, mean: float, var: float, horizon: int, binning: tuple,
                      scored: np.ndarray) -> Any:
    """The prediction of every scored plan of a pruned replan, as the general path makes it
    (for :attr:`Planner.last_prediction <missionsim.planning.step.Planner.last_prediction>`,
    read before the next replan)."""
    from missionsim.health.ekf import ekf_predict

    drives, n_ticks = bin_plans(horizon, *binning), binning[1]
    if scored.size < n_ticks.size:
        drives, n_ticks = drives[scored], n_ticks[scored]
    return ekf_predict(prognoser.model, mean, var, drives, n_ticks, prognoser.z_alpha)


# ---- the bound ---------------------------------------------------------------------------------

def _log_h(z: np.ndarray) -> np.ndarray:
    """log h(z), h(z) = E[max(X, 0)] of X ~ N(z, 1) = z Phi(z) + phi(z) (for z < 0 through the
    scaled complementary error function, without cancellation)."""
    from scipy.special import erfcx, ndtr

    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    pos = z >= 0.0
    zp = z[pos]
    out[pos] = np.log(zp * ndtr(zp) + np.exp(-0.5 * zp * zp) * INV_SQRT_2PI)
    u = -z[~pos]
    mills = math.sqrt(math.pi / 2.0) * erfcx(u * INV_SQRT2)  # Phi(-u) / phi(u)
    out[~pos] = -0.5 * u * u + math.log(INV_SQRT_2PI) + np.log1p(-u * mills)
    return out


@functools.cache
def growth_constant(p2: float, reach: float = 40.0) -> float:
    """c(p2) >= sup_z Phi(z) h(z)^(p2 - 1), and >= 9^(p2 - 1), for P2_RANGE[0] <= p2 <= 1.

    One EKF tick multiplies the standard deviation by its Jacobian, and
    jac * sd = sd + K p2 sd^p2 Phi(z) h(z)^(p2 - 1) (z = mean / sd; for z > 9 the compiled
    tick's sd + K p2 sd^p2 z^(p2 - 1)), so sd' <= sd + K p2 c sd^p2 + sqrt(q) whatever the mean.
    Phi and h increase, so on each interval [a, b] of a grid over [-reach, reach] the sup is at
    most Phi(b) h(a)^(p2 - 1) (a grid of step 0.05, then of step 0.001 on the intervals whose
    bound reaches the largest value on the grid); beyond it, z^(p2 - 1) <= 9^(p2 - 1) above and the Mills-ratio
    bound Phi(-u) h(-u)^(p2 - 1) <= phi(u)^p2 (u^2 + 3)^(1 - p2) / u, decreasing from
    u = reach, below (docs/design.md)."""
    from scipy.special import log_ndtr

    if not P2_RANGE[0] <= p2 <= P2_RANGE[1]:
        raise ValueError(f"the growth bound holds for {P2_RANGE[0]} <= p2 <= 1, not {p2}")
    def upper(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # log of the sup's bound on [a, b]
        return log_ndtr(b) + (p2 - 1.0) * _log_h(a)

    coarse = np.linspace(-reach, reach, 1601)  # then only the intervals that may hold the sup
    log_g = log_ndtr(coarse) + (p2 - 1.0) * _log_h(coarse)
    bounds = upper(coarse[:-1], coarse[1:])
    near = np.flatnonzero(bounds >= log_g.max())
    fine = (coarse[near][:, None] + (coarse[1] - coarse[0]) * np.linspace(0.0, 1.0, 51)).ravel()
    fine = fine.reshape(near.size, 51)
    log_sup = float(np.max(upper(fine[:, :-1], fine[:, 1:])))
    u = reach
    log_tail = p2 * (-0.5 * u * u + math.log(INV_SQRT_2PI)) + (1.0 - p2) * math.log(u * u + 3.0) \
        - math.log(u)
    return float(max(math.exp(log_sup), 9.0 ** (p2 - 1.0), math.exp(log_tail)) * (1.0 + 1e-9))


@numba.njit(cache=True)
def ekf_bound(mean0: float, var0: float, k_first: float, k_rest: float, n_ticks: int, q: float,
              floor: float, z_alpha: float, p2: float, growth: float
              ) -> float:  # pragma: no cover - compiled
    """An upper bound of the EKF's alpha-quantile mean + z_alpha sd, at every tick up to
    ``n_ticks``, of the Paris law's compiled prediction from N(mean0, var0) along any plan
    whose first tick's drive is in [0, k_first] and every later one's in [0, k_rest]
    (``growth`` = :func:`growth_constant` of p2).

    The bound (M, S) of (mean, sd) steps as
    M' = M + K (max(M, 0) + S phi(0))^p2 (the drift at fbar = E max(f, 0) <= mean+ + sd phi(0)),
    S' = S + K p2 growth S^p2 + sqrt(q) (sd floored as the tick floors it), then the hold at
    the floor: floor + S' h((M' - floor) / S'), the held mean of N(M', S'^2), which increases
    in both (a held variance never exceeds the variance).  Each is non-decreasing in M, S, K
    and t, so the bound at ``n_ticks`` bounds every tick (docs/design.md)."""
    M = mean0
    S = math.sqrt(max(var0, 0.0))
    root_q = math.sqrt(max(q, 0.0))
    root = p2 == 0.5
    for t in range(n_ticks):
        K = k_first if t == 0 else k_rest
        St = max(S, SD_FLOOR)
        fbar = max(M, 0.0) + St * INV_SQRT_2PI
        M1 = M + K * (math.sqrt(fbar) if root else fbar ** p2)
        S1 = St + K * p2 * growth * (math.sqrt(St) if root else St ** p2) + root_q
        if floor > -np.inf:
            d = M1 - floor
            z = d / S1
            if z > 9.0:  # h(z) - z <= phi(z) <= phi(9)
                M1 = M1 + S1 * PHI_9
            else:
                held = floor + d * 0.5 * math.erfc(-z * INV_SQRT2) \
                    + S1 * math.exp(-0.5 * z * z) * INV_SQRT_2PI
                M1 = max(M1, held)
        M = M1
        S = S1
    return M + max(z_alpha, 0.0) * S
