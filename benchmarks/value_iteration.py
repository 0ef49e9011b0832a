"""Benchmark: value iteration on random sparse MDPs (A = 4, 5 successors, γ = 0.99).

For S = 10,000 and S = 1,000,000 it measures, in one run and on this machine:

* setup time: ``rewardlab.mdp.TabularMDP`` from a CSR matrix (validation, O(transitions)); the
  plain scipy.sparse baseline splitting it into one ``S × S`` CSR matrix per action; and
  ``pymdptoolbox.mdp.ValueIteration``'s constructor (S = 10,000 only; it is O(S²·A));
* time per Bellman backup (median over repeats) of rewardlab (default threads and one thread),
  of the baseline ``Q[:, a] = R[:, a] + γ P_a V; V = max_a Q`` and of pymdptoolbox;
* the bytes a backup must move (CSR data, indices and indptr, r, V read and written) against the
  memory bandwidth measured here with a large numpy copy (bytes read + written per second),
  i.e. how far each backup is from the memory-bandwidth floor.

Run: ``python benchmarks/value_iteration.py`` (``--quick`` for S = 10,000 only). A script, not a
test: it prints numbers and ratios measured in the same run.
"""

from __future__ import annotations

import argparse
import gc
import time
import warnings
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from rewardlab.mdp import TabularMDP, random_mdp, value_iteration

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
    setup_reps = 3
    mdp_holder: list[TabularMDP] = []

    def build() -> None:
        mdp_holder.clear()
        mdp_holder.append(TabularMDP(p_csr, r, GAMMA))

    t_setup = median_time(build, setup_reps)
    mdp = mdp_holder[0]
    per_action_holder: list[list[sp.csr_matrix]] = []

    def split() -> None:
        per_action_holder.clear()
        per_action_holder.append([p_csr[a::N_ACTIONS].tocsr() for a in range(N_ACTIONS)])

    t_base_setup = median_time(split, setup_reps)
    per_action = per_action_holder[0]
    print(
        f"setup   rewardlab TabularMDP: {t_setup * 1e3:9.1f} ms   baseline split per action: "
        f"{t_base_setup * 1e3:9.1f} ms"
    )

    n1, n2 = (5, 25) if large else (20, 420)
    reps = 5

    def ours(threads: int | None, iters: int) -> Callable[[], object]:
        return lambda: value_iteration(
            mdp, epsilon=1e-300, max_iter=iters, raise_on_cap=False, n_threads=threads
        )

    def differential(make: Callable[[int], Callable[[], object]]) -> tuple[float, float]:
        """(seconds per backup, fixed seconds per call) from runs of n1 and n2 backups."""
        t1 = median_time(make(n1), reps)
        t2 = median_time(make(n2), reps)
        per = (t2 - t1) / (n2 - n1)
        return per, t1 - n1 * per

    t_ours, fixed = differential(lambda n: ours(None, n))
    t_ours1, fixed1 = differential(lambda n: ours(1, n))

    def base_loop(iters: int) -> Callable[[], object]:
        def loop() -> None:
            v = np.zeros(n_states)
            for _ in range(iters):
                v_new = baseline_backup(per_action, r, v)
                _ = float(np.max(np.abs(v_new - v)))
                v = v_new

        return loop

    t_base, _ = differential(base_loop)
    need = backup_bytes(mdp.transitions, n_states)
    floor = need / bandwidth
    print(f"bytes per backup: {need / 1e6:.1f} MB -> memory-bandwidth floor {floor * 1e3:.3f} ms")
    print(
        f"per backup  rewardlab: {t_ours * 1e3:8.3f} ms ({t_ours / floor:4.2f}x floor)   "
        f"rewardlab 1 thread: {t_ours1 * 1e3:8.3f} ms ({t_ours1 / floor:4.2f}x floor)"
    )
    print(
        f"            fixed cost per value_iteration call (private reordered copy of P, final "
        f"Q): {fixed * 1e3:.1f} ms ({fixed1 * 1e3:.1f} ms with 1 thread)"
    )
    print(
        f"per backup  scipy.sparse baseline: {t_base * 1e3:8.3f} ms ({t_base / floor:4.2f}x "
        f"floor)  -> rewardlab is {t_base / t_ours:.2f}x faster "
        f"({t_base / t_ours1:.2f}x on one thread)"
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
            f"full solve to ε = 1e-6: {res.iterations} backups, "
            f"{time.perf_counter() - t0:.3f} s, error bound {res.error_bound:.2e}"
        )
    if with_mdptoolbox:
        run_mdptoolbox(per_action, r, mdp, t_ours, t_setup, floor)


def run_mdptoolbox(
    per_action: list[sp.csr_matrix],
    r: np.ndarray,
    mdp: TabularMDP,
    t_ours: float,
    t_setup: float,
    floor: float,
) -> None:
    try:
        import mdptoolbox.mdp as mdpt
    except ImportError:
        print("pymdptoolbox: not installed (pip install pymdptoolbox) — skipped")
        return
    warnings.filterwarnings("ignore", category=sp.SparseEfficiencyWarning)
    t0 = time.perf_counter()
    vi = mdpt.ValueIteration(per_action, r, GAMMA, epsilon=0.01, max_iter=1000)
    t_ctor = time.perf_counter() - t0

    def loop(iters: int) -> Callable[[], object]:
        def go() -> None:
            vi.V = np.zeros(mdp.n_states)
            vi.iter = 0
            vi.max_iter = iters
            vi.thresh = -1.0  # never met: exactly `iters` backups
            vi.run()

        return go

    t_it = (median_time(loop(220), 3) - median_time(loop(20), 3)) / 200
    print(f"pymdptoolbox constructor: {t_ctor:.2f} s ({t_ctor / t_setup:.0f}x rewardlab's setup)")
    print(
        f"per backup  pymdptoolbox: {t_it * 1e3:8.3f} ms ({t_it / floor:4.2f}x floor) -> "
        f"rewardlab is {t_it / t_ours:.2f}x faster"
    )
    loop(6)()
    ours = value_iteration(mdp, epsilon=1e-300, max_iter=5, raise_on_cap=False).values
    print(
        f"agreement after 6 backups: max |V_rewardlab − V_pymdptoolbox| = "
        f"{np.max(np.abs(np.asarray(vi.V) - ours)):.2e}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="S = 10,000 only")
    parser.add_argument("--no-mdptoolbox", action="store_true", help="skip pymdptoolbox")
    args = parser.parse_args()
    bw = copy_bandwidth()
    print(f"memory bandwidth (numpy copy of 1 GiB, read + write): {bw / 1e9:.1f} GB/s")
    run(10_000, bw, with_mdptoolbox=not args.no_mdptoolbox)
    if not args.quick:
        gc.collect()
        run(1_000_000, bw, with_mdptoolbox=False)


if __name__ == "__main__":
    main()
