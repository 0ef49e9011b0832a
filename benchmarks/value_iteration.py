"""Benchmark: value iteration on random sparse MDPs (A = 4, 5 successors, γ = 0.99).

For S = 10,000 and S = 1,000,000 it measures, in one run and on this machine:

* setup time: ``rewardlab.mdp.TabularMDP`` from a CSR matrix (validation, O(transitions)); the
  plain scipy.sparse baseline splitting it into one ``S × S`` CSR matrix per action; and
  ``pymdptoolbox.mdp.ValueIteration``'s constructor (S = 10,000 only; it is O(S²·A));
* time per Bellman backup of rewardlab, of the baseline ``Q[:, a] = R[:, a] + γ P_a V;
  V = max_a Q`` and of pymdptoolbox, from runs of n₁ and n₂ backups (the difference removes
  fixed per-call costs, which are printed apart), and the **end-to-end** ratio of a solve of n₂
  backups with every side's setup and fixed costs included;
* the bytes a backup must move (CSR data, indices and indptr, r, V read and written) against the
  memory bandwidth measured here with a large numpy copy (bytes read + written per second),
  i.e. how far each backup is from the memory-bandwidth floor.

Fair by construction (see ``benchmarks/timing.py``): all sides are interleaved in the same
repeats; BLAS/OpenMP are pinned to one thread and rewardlab runs with ``n_threads=1`` in every
headline ratio (scipy.sparse and pymdptoolbox are single-threaded); rewardlab on 2 threads is
shown on its own line, against itself. Every timed side is warm (one untimed call first: numba
compilation, page faults); setup times are the cold cost of building each side's data.

Run: ``python benchmarks/value_iteration.py`` (``--quick`` for S = 10,000 only). A script, not a
test: it prints numbers and ratios measured in the same run.
"""

from __future__ import annotations

from timing import interleaved, medians, pin_threads, thread_line

pin_threads(1)  # before numpy: every side on one BLAS/OpenMP thread

import argparse  # noqa: E402
import gc  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

from rewardlab.mdp import TabularMDP, random_mdp, value_iteration  # noqa: E402

GAMMA = 0.99
N_ACTIONS = 4
N_SUCCESSORS = 5


def median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def copy_bandwidth(n_bytes: int = 2**30, repeats: int = 7) -> float:
    """Bytes read + written per second by ``np.copyto`` of a large array (STREAM 'copy')."""
    src = np.ones(n_bytes // 8)
    dst = np.empty_like(src)
    np.copyto(dst, src)  # fault the pages in
    return 2 * n_bytes / median_time(lambda: np.copyto(dst, src), repeats)


def backup_bytes(p: sp.csr_matrix, n_states: int) -> int:
    """Compulsory traffic of one backup: P (data, indices, indptr), r, V in, V out."""
    n_rows = p.shape[0]
    return (
        p.data.nbytes
        + p.indices.nbytes
        + p.indptr.nbytes
        + 8 * n_rows  # r(s, a)
        + 16 * n_states  # V read, V_new written
    )


def baseline_backup(per_action: list[sp.csr_matrix], r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The textbook scipy.sparse backup: one S×S matrix per action, then a max over actions."""
    q = np.empty(r.shape)
    for a, p_a in enumerate(per_action):
        q[:, a] = r[:, a] + GAMMA * (p_a @ v)
    return q.max(axis=1)


def run(n_states: int, bandwidth: float, with_mdptoolbox: bool) -> None:
    print(f"\n=== S = {n_states:,}, A = {N_ACTIONS}, {N_SUCCESSORS} successors, γ = {GAMMA} ===")
    t0 = time.perf_counter()
    gen = random_mdp(n_states, N_ACTIONS, N_SUCCESSORS, seed=0, gamma=GAMMA)
    print(
        f"random_mdp generation: {time.perf_counter() - t0:.3f} s, {gen.n_transitions:,} "
        "transitions"
    )
    p_csr, r = gen.transitions, np.array(gen.expected_reward)
    large = n_states >= 1_000_000
    built: dict[str, object] = {}

    def build() -> None:
        built["mdp"] = TabularMDP(p_csr, r, GAMMA)

    def split() -> None:
        built["per_action"] = [p_csr[a::N_ACTIONS].tocsr() for a in range(N_ACTIONS)]

    setup = medians(interleaved({"rewardlab": build, "baseline": split}, repeats=3, warmup=0))
    mdp = built["mdp"]
    per_action = built["per_action"]
    assert isinstance(mdp, TabularMDP) and isinstance(per_action, list)
    print(
        f"setup (cold, medians of 3, interleaved)   rewardlab TabularMDP: "
        f"{setup['rewardlab'] * 1e3:9.1f} ms   baseline split per action: "
        f"{setup['baseline'] * 1e3:9.1f} ms"
    )

    n1, n2 = (5, 25) if large else (20, 420)
    reps = 5

    def ours(threads: int, iters: int) -> Callable[[], object]:
        return lambda: value_iteration(
            mdp, epsilon=1e-300, max_iter=iters, raise_on_cap=False, n_threads=threads
        )

    def base_loop(iters: int) -> Callable[[], object]:
        def loop() -> None:
            v = np.zeros(n_states)
            for _ in range(iters):
                v_new = baseline_backup(per_action, r, v)
                _ = float(np.max(np.abs(v_new - v)))
                v = v_new

        return loop

    sides: dict[str, Callable[[], object]] = {}
    for n in (n1, n2):
        sides[f"rewardlab/{n}"] = ours(1, n)
        sides[f"rewardlab 2 threads/{n}"] = ours(2, n)
        sides[f"baseline/{n}"] = base_loop(n)
    vi = None
    if with_mdptoolbox:
        vi, t_ctor = mdptoolbox_solver(per_action, r)
        if vi is not None:
            for n in (n1, n2):
                sides[f"pymdptoolbox/{n}"] = mdptoolbox_loop(vi, n_states, n)
    med = medians(interleaved(sides, repeats=reps, warmup=1))

    def per_backup(name: str) -> tuple[float, float]:
        """(seconds per backup, fixed seconds per call) from the runs of n1 and n2 backups."""
        t1, t2 = med[f"{name}/{n1}"], med[f"{name}/{n2}"]
        per = (t2 - t1) / (n2 - n1)
        return per, t1 - n1 * per

    t_ours, fixed = per_backup("rewardlab")
    t_ours2, fixed2 = per_backup("rewardlab 2 threads")
    t_base, fixed_base = per_backup("baseline")
    need = backup_bytes(mdp.transitions, n_states)
    floor = need / bandwidth
    print(f"bytes per backup: {need / 1e6:.1f} MB -> memory-bandwidth floor {floor * 1e3:.3f} ms")
    print(f"warm, medians of {reps} interleaved repeats, differences of {n1}- and {n2}-backup runs")
    print(
        f"per backup  rewardlab (1 thread): {t_ours * 1e3:8.3f} ms ({t_ours / floor:4.2f}x floor)"
        f"   scipy.sparse baseline (1 thread): {t_base * 1e3:8.3f} ms "
        f"({t_base / floor:4.2f}x floor) -> rewardlab is {t_base / t_ours:.2f}x faster"
    )
    print(
        f"            fixed cost per value_iteration call (private reordered copy of P, final "
        f"Q): rewardlab {fixed * 1e3:.1f} ms, baseline {fixed_base * 1e3:.1f} ms"
    )
    end_ours = setup["rewardlab"] + med[f"rewardlab/{n2}"]
    end_base = setup["baseline"] + med[f"baseline/{n2}"]
    print(
        f"end to end, setup + {n2} backups: rewardlab {end_ours:.3f} s, baseline {end_base:.3f} s"
        f" -> rewardlab is {end_base / end_ours:.2f}x faster with every fixed cost counted"
    )
    print(
        f"rewardlab on 2 threads (compare with rewardlab on 1): {t_ours2 * 1e3:8.3f} ms per "
        f"backup ({t_ours / t_ours2:.2f}x its 1-thread speed), fixed {fixed2 * 1e3:.1f} ms"
    )
    # correctness: the same operator gives the same iterates; `values` after 5 backups is
    # max_a Q(V_5) = V_6
    ref = np.zeros(n_states)
    for _ in range(6):
        ref = baseline_backup(per_action, r, ref)
    ours6 = value_iteration(mdp, epsilon=1e-300, max_iter=5, raise_on_cap=False).values
    print(
        f"agreement after 6 backups: max |V_rewardlab − V_baseline| = "
        f"{np.max(np.abs(ours6 - ref)):.2e}"
    )
    if not large:
        t0 = time.perf_counter()
        res = value_iteration(mdp, epsilon=1e-6)
        print(
            f"full solve to ε = 1e-6 (default threads): {res.iterations} backups, "
            f"{time.perf_counter() - t0:.3f} s, error bound {res.error_bound:.2e}"
        )
    if vi is not None:
        t_it, _ = per_backup("pymdptoolbox")
        print(
            f"pymdptoolbox constructor (cold, once): {t_ctor:.2f} s "
            f"({t_ctor / setup['rewardlab']:.0f}x rewardlab's setup)"
        )
        print(
            f"per backup  pymdptoolbox (1 thread): {t_it * 1e3:8.3f} ms ({t_it / floor:4.2f}x "
            f"floor) -> rewardlab is {t_it / t_ours:.2f}x faster; end to end (constructor + "
            f"{n2} backups) {(t_ctor + med[f'pymdptoolbox/{n2}']) / end_ours:.1f}x"
        )
        mdptoolbox_loop(vi, n_states, 6)()
        print(
            f"agreement after 6 backups: max |V_rewardlab − V_pymdptoolbox| = "
            f"{np.max(np.abs(np.asarray(vi.V) - ours6)):.2e}"
        )


def mdptoolbox_solver(per_action: list[sp.csr_matrix], r: np.ndarray) -> tuple[object, float]:
    """pymdptoolbox's ValueIteration and its constructor's time, or (None, 0) if missing."""
    try:
        import mdptoolbox.mdp as mdpt
    except ImportError:
        print("pymdptoolbox: not installed (pip install pymdptoolbox) — skipped")
        return None, 0.0
    warnings.filterwarnings("ignore", category=sp.SparseEfficiencyWarning)
    t0 = time.perf_counter()
    vi = mdpt.ValueIteration(per_action, r, GAMMA, epsilon=0.01, max_iter=1000)
    return vi, time.perf_counter() - t0


def mdptoolbox_loop(vi: object, n_states: int, iters: int) -> Callable[[], None]:
    """Exactly ``iters`` pymdptoolbox backups from V = 0."""

    def go() -> None:
        vi.V = np.zeros(n_states)  # type: ignore[attr-defined]
        vi.iter = 0  # type: ignore[attr-defined]
        vi.max_iter = iters  # type: ignore[attr-defined]
        vi.thresh = -1.0  # type: ignore[attr-defined]  # never met: exactly `iters` backups
        vi.run()  # type: ignore[attr-defined]

    return go


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="S = 10,000 only")
    parser.add_argument("--no-mdptoolbox", action="store_true", help="skip pymdptoolbox")
    args = parser.parse_args()
    bw = copy_bandwidth()
    print(thread_line() + "; rewardlab n_threads=1 unless a line says otherwise")
    print(f"memory bandwidth (numpy copy of 1 GiB, read + write): {bw / 1e9:.1f} GB/s")
    run(10_000, bw, with_mdptoolbox=not args.no_mdptoolbox)
    if not args.quick:
        gc.collect()
        run(1_000_000, bw, with_mdptoolbox=False)


if __name__ == "__main__":
    main()
