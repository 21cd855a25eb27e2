"""Executors that run a campaign's jobs: a local thread pool, a Dask cluster or a Ray cluster.

:func:`make_executor` returns a ``concurrent.futures.Executor``; the campaign only calls
``submit`` and ``shutdown`` on it. Each job starts its own ``launch_all`` process, so the local
engine is a thread pool and a cluster worker runs one job at a time (one thread, one CPU).

Without an address the cluster engines start a private cluster on this machine, bound to the
loopback interface and without a dashboard; with one they join a running scheduler (Dask, e.g.
``tcp://10.0.0.5:8786``) or cluster (Ray, e.g. ``ray://10.0.0.5:10001`` or ``10.0.0.5:6379``).
Every worker imports ``dlgp_cbf_ros`` to run a job and starts each ``launch_all`` run with its
own interpreter (:mod:`dlgp_cbf_ros.launcher.warm`), so each worker machine needs this package
and its dependencies in the interpreter the worker runs (the same venv, with the checkout on
``PYTHONPATH`` or ``pip install .``), and the worlds and ``--out`` at the same paths (a shared
file system). Dask's ``Client.upload_file`` is not enough: it ships single modules or an egg to
the worker process, never to the ``launch_all`` processes the jobs start.

The campaign resubmits a job whose worker was lost (``run_campaign``), so the clusters started
here do not retry on their own: Dask's scheduler gets ``allowed-failures`` 0 (a worker death
fails the task with ``KilledWorker``) and Ray tasks ``max_retries`` 0 (``WorkerCrashedError``).
A scheduler joined by address keeps its own setting (Dask's default is 3 silent retries before
``KilledWorker``; start it with ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=0`` for exactly
one retry, the campaign's).
"""

from concurrent.futures import Executor, ThreadPoolExecutor
import os

ENGINES = ('local', 'dask', 'ray')
LOOPBACK = '127.0.0.1'


def make_executor(kind, workers, address=None):
    """Return an executor of engine ``kind`` running at most ``workers`` jobs at once.

    Parameters
    ----------
    kind : str
        One of :data:`ENGINES`.
    workers : int
        Jobs at once: threads (local) or worker processes of the cluster started here. With
        ``address`` the joined cluster's size decides and ``workers`` is ignored.
    address : str, optional
        Scheduler (Dask) or cluster (Ray) to join; not allowed for ``local``.

    Returns
    -------
    concurrent.futures.Executor
        ``shutdown()`` also stops the cluster started here, or leaves the joined one.

    Raises
    ------
    ValueError
        For an unknown engine or an address given to ``local``.
    """
    if kind not in ENGINES:
        raise ValueError(f'unknown executor {kind!r} (one of {", ".join(ENGINES)})')
    if kind == 'local':
        if address is not None:
            raise ValueError('--address needs a cluster executor (dask or ray)')
        return ThreadPoolExecutor(max_workers=workers)
    return DaskExecutor(workers, address) if kind == 'dask' else RayExecutor(workers, address)


class DaskExecutor(Executor):
    """Jobs as Dask tasks, on a ``distributed.LocalCluster`` or the scheduler at ``address``."""

    def __init__(self, workers, address=None):
        import dask
        from distributed import Client, LocalCluster
        self._cluster = None
        if address is None:
            # Non-daemonic worker processes may fork their runs from a warm server
            # (dlgp_cbf_ros.launcher.warm); a daemonic one starts them the plain way.
            with dask.config.set({'distributed.scheduler.allowed-failures': 0,
                                  'distributed.worker.daemon': False}):
                # The scheduler's HTTP endpoints (health, metrics; no dashboard) on a free
                # loopback port instead of 8787, which another cluster may hold.
                self._cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, host=LOOPBACK,
                    dashboard_address=None,
                    scheduler_kwargs={'dashboard_address': f'{LOOPBACK}:0'})
            self._client = Client(self._cluster)
        else:
            self._client = Client(address)
        # pure=False: a resubmitted job is a new task, not the failed one looked up by key.
        self._executor = self._client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs):
        """Run ``fn(*args, **kwargs)`` on a worker; return a ``concurrent.futures.Future``."""
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait=True, *, cancel_futures=False):
        """Wait for (or cancel) the submitted jobs, then disconnect and stop the local cluster."""
        self._executor.shutdown(wait=wait and not cancel_futures)
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _call(fn, args, kwargs):
    """Body of every Ray task: ``fn(*args, **kwargs)``."""
    return fn(*args, **kwargs)


class RayExecutor(Executor):
    """Jobs as Ray tasks of one CPU each, on a new local instance or the cluster at ``address``.

    The local instance is started with ``address='local'`` (``None`` would join a cluster named
    by ``RAY_ADDRESS`` or the last one started on this machine), without a dashboard, with
    ``workers`` CPUs and every process listening on the loopback address only. Ray's usage
    statistics, which would be sent out of the machine, are disabled in either case.
    """

    def __init__(self, workers, address=None):
        os.environ['RAY_USAGE_STATS_ENABLED'] = '0'
        if address is None:
            # Read when ray is first imported: a single-node instance whose node address is
            # the loopback one (otherwise Ray binds every interface and advertises the node IP).
            os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = '0'
        import ray
        self._ray = ray
        if address is None:
            ray.init(address='local', include_dashboard=False, num_cpus=workers,
                     _node_ip_address=LOOPBACK)
        else:
            ray.init(address=address)
        self._task = ray.remote(num_cpus=1, max_retries=0)(_call)
        self._refs = []

    def submit(self, fn, /, *args, **kwargs):
        """Run ``fn(*args, **kwargs)`` as a Ray task; return a ``concurrent.futures.Future``."""
        ref = self._task.remote(fn, args, kwargs)
        self._refs.append(ref)
        return ref.future()

    def shutdown(self, wait=True, *, cancel_futures=False):
        """Wait for (or cancel) the submitted tasks, then leave (and stop) the Ray instance."""
        if cancel_futures:
            for ref in self._refs:
                self._ray.cancel(ref, force=True)
        elif wait and self._refs:
            self._ray.wait(self._refs, num_returns=len(self._refs))
        self._ray.shutdown()
