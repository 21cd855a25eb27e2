"""Benchmark: DLGP-CBF fit + one evaluation (h, grad h, dh/dt) against the paper's formula.

``python -m dlgp_cbf_ros.bench.barrier [--sizes 30 100 300 1000] [--repeats 50]``

For each N it prints the median wall time of ``fit`` + ``evaluate`` of :class:`DLGPCBF` with the
literal weights (the same function the paper defines) and with the default positive weights, and
the median time of a literal implementation of the paper's Kronecker-product formula for dh/dt
(kept here as the reference), plus their ratio and the relative difference of the dh/dt values,
all measured in the same run.
"""

import argparse
import os
import time

import numpy as np
import scipy.linalg

from dlgp_cbf_ros.barrier import DLGPCBF

LENGTH_SCALE, C_S, D_SHIFT, NUGGET = 0.9, 1.0, 0.1, 1e-4


def scene(count, seed=0):
    """Obstacle cells on noisy arcs, each with its own velocity; a query 1.5 m from them."""
    rng = np.random.default_rng(seed)
    clusters = max(1, count // 30)
    centres = rng.uniform(-6.0, 6.0, size=(clusters, 2))
    which = np.arange(count) % clusters
    angles = rng.uniform(0.0, 2.0 * np.pi, size=count)
    radii = 0.3 + rng.normal(scale=0.008, size=count)
    points = centres[which] + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    velocities = rng.normal(scale=0.5, size=(clusters, 2))[which]
    query = centres[0] + np.array([1.5, 0.2])
    return points, velocities, query


def kronecker_reference(points, velocities, query):
    """h, grad h, dh/dt exactly as the paper writes them (vec(K), Kronecker product)."""
    count = len(points)
    l2 = LENGTH_SCALE ** 2
    diff = points[:, None, :] - points[None, :, :]
    kernel = np.exp(-np.sum(diff ** 2, axis=-1) / (2 * l2))
    inverse = scipy.linalg.inv(kernel + NUGGET * np.eye(count))
    k_tilde = np.exp(-np.sum((query - points) ** 2, axis=1) / (2 * l2))
    weights = inverse @ np.ones(count)
    mu = k_tilde @ weights
    h = -C_S * np.log(mu) - D_SHIFT
    dk_dp = -(k_tilde[:, None] * (query - points)) / l2
    grad = -C_S * (weights @ dk_dp) / mu
    sum_dk = np.zeros(count * count)  # sum_r dvec(K)/dd_r v_r
    sum_dk_tilde = np.zeros(count)
    for r in range(count):
        block = np.zeros((count, count, 2))  # dK_ij / dd_r
        block[r, :, :] = -(kernel[r, :, None] * diff[r, :, :]) / l2
        block[:, r, :] = -(kernel[:, r, None] * -diff[:, r, :]) / l2
        block[r, r, :] = 0.0
        # vec() stacks columns: entry (i, j) goes to j * N + i.
        sum_dk += block.transpose(1, 0, 2).reshape(count * count, 2) @ velocities[r]
        dk_tilde = np.zeros((count, 2))
        dk_tilde[r] = k_tilde[r] * (query - points[r]) / l2
        sum_dk_tilde += dk_tilde @ velocities[r]
    row = np.kron(np.ones(count) @ inverse, k_tilde @ inverse)
    dh_dt = C_S * (row @ sum_dk) / mu - C_S * (np.ones(count) @ inverse @ sum_dk_tilde) / mu
    return h, grad, dh_dt


def median_seconds(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def run(sizes, repeats, reference_budget):
    """Print the Markdown table; return its rows."""
    print(f'OPENBLAS_CORETYPE={os.environ.get("OPENBLAS_CORETYPE", "(unset)")}, '
          f'cores={os.cpu_count()}, repeats={repeats}')
    print('| N | fit+evaluate, paper weights [ms] | fit+evaluate, positive weights [ms] '
          '| points kept | Kronecker reference [ms] | ratio | rel. diff dh/dt |')
    print('|---|---|---|---|---|---|---|')
    rows = []
    for count in sizes:
        points, velocities, query = scene(count)

        barriers = {weights: DLGPCBF(LENGTH_SCALE, C_S, D_SHIFT, NUGGET, weights=weights)
                    for weights in ('paper', 'positive')}

        def fast(weights):
            # What the node does per new scan: one fit, then an evaluation (construction is
            # once per node and not timed).
            cbf = barriers[weights]
            cbf.fit(points, velocities)
            return cbf, cbf.evaluate(query)

        fast('paper')
        fast('positive')
        paper_time = median_seconds(lambda: fast('paper'), repeats)
        positive_time = median_seconds(lambda: fast('positive'), repeats)
        kept = fast('positive')[0].fit_status.n_used
        start = time.perf_counter()
        reference = kronecker_reference(points, velocities, query)
        first = time.perf_counter() - start
        reference_repeats = int(max(1, min(repeats, reference_budget // max(first, 1e-9))))
        reference_time = min(first, median_seconds(
            lambda: kronecker_reference(points, velocities, query), reference_repeats - 1)
        ) if reference_repeats > 1 else first
        value = fast('paper')[1]
        difference = abs(value.dh_dt - reference[2]) / abs(reference[2])
        rows.append((count, paper_time, positive_time, kept, reference_time))
        print(f'| {count} | {paper_time * 1e3:.3f} | {positive_time * 1e3:.3f} | {kept} '
              f'| {reference_time * 1e3:.1f} | {reference_time / paper_time:.0f} '
              f'| {difference:.1e} |', flush=True)
    return rows


def main(args=None):
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[30, 100, 300, 1000])
    parser.add_argument('--repeats', type=int, default=50)
    parser.add_argument('--reference-budget', type=float, default=10.0,
                        help='seconds allowed for repeating the reference per N')
    options = parser.parse_args(args)
    run(options.sizes, options.repeats, options.reference_budget)


if __name__ == '__main__':
    main()
