"""Run ``launch_all`` episodes in fresh processes without paying the stack's imports each time.

A campaign starts hundreds of ``launch_all`` processes, and each one spent about 2.5 s of its
life importing rclpy, pybullet, scipy, scikit-learn, filterpy and the nodes before its first
simulated step (``python -X importtime``), a fifth of a typical campaign run. Here each run is
forked from a server process that has already imported them: :mod:`multiprocessing`'s
``forkserver``, started once per calling process, single-threaded, so forking it is safe even
when the caller runs threads (the local engine's pool, a Ray worker). Every run is still a
process of its own, with the caller's environment and working directory of the moment, and
nothing of one run survives into the next (the server itself never runs an episode).

A daemonic process may not start children (:mod:`multiprocessing`; Dask's worker processes are
daemonic unless ``distributed.worker.daemon`` is false): there the run is started the plain way,
``python -m dlgp_cbf_ros.launch_all``. Both ways give the same exit code and the same files.
"""

import ctypes
import importlib
import multiprocessing
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import threading

# Imported by the server once; a run forked from it finds them in sys.modules.
PRELOADED_MODULES = ['dlgp_cbf_ros.launch_all', 'dlgp_cbf_ros.nodes.sim_node',
                     'dlgp_cbf_ros.nodes.perception_node', 'dlgp_cbf_ros.nodes.barrier_node',
                     'dlgp_cbf_ros.nodes.controller_node', 'dlgp_cbf_ros.nodes.driver_node',
                     'dlgp_cbf_ros.control.mpc_dcbf']
LAUNCH_ALL = 'dlgp_cbf_ros.launch_all:main'
# Value of a forked run's returned code until its entry function has returned.
NOT_RETURNED = -(2 ** 62)
PR_SET_PDEATHSIG = 1  # prctl option (Linux): signal a process gets when its parent dies
_PRCTL = getattr(ctypes.CDLL(None, use_errno=True), 'prctl', None)
_CONTEXT = multiprocessing.get_context('forkserver')
_CONTEXT.set_forkserver_preload(PRELOADED_MODULES)


def die_with_parent():
    """In a new ``launch_all`` process: be killed when the process that started it dies.

    Without it, a killed campaign or cluster worker would leave its runs going on, writing into
    the directories that the resumed campaign or the retried job runs again.
    """
    if _PRCTL is not None:
        _PRCTL(PR_SET_PDEATHSIG, signal.SIGKILL)


def die_with_caller(caller_alive):
    """In a forked run: be killed when the end of ``caller_alive``'s pipe closes.

    The run's parent is the server, which lives as long as any run it forked, so the parent's
    death cannot be the signal; the caller holds the pipe's other end until the run ends, and the
    kernel closes it when the caller dies.
    """
    def wait_then_die():
        try:
            caller_alive.recv()
        except EOFError:
            pass
        os.kill(os.getpid(), signal.SIGKILL)
    threading.Thread(target=wait_then_die, name='die_with_caller', daemon=True).start()


def run_launch_all(arguments, timeout, entry=LAUNCH_ALL):
    """Run ``launch_all`` with ``arguments`` in a new process and wait for it.

    Parameters
    ----------
    arguments : list of str
        Command-line arguments of ``launch_all`` (without the program name).
    timeout : float
        Wall time after which the run is killed [s].
    entry : str
        ``module:function`` the forked process runs with ``arguments`` (``launch_all``'s
        ``main``; tests give another one). A daemonic caller can run only ``launch_all``.

    Returns
    -------
    returncode : int
        The exit code of ``launch_all``, or ``-N`` if signal N ended the process (as
        :attr:`subprocess.CompletedProcess.returncode`).
    stderr : str
        What the run wrote on its standard error (and, forked, its standard output). When a
        forked process exits with another code than its ``main`` returned (so after ``main``,
        in the interpreter's or multiprocessing's shutdown), a last line says so.

    Raises
    ------
    subprocess.TimeoutExpired
        If the run was still going after ``timeout`` (it is killed).
    ValueError
        If a daemonic caller asks for another ``entry``.
    """
    arguments = [str(argument) for argument in arguments]
    if multiprocessing.current_process().daemon:
        if entry != LAUNCH_ALL:
            raise ValueError(f'a daemonic caller can run only {LAUNCH_ALL}, not {entry}')
        result = subprocess.run([sys.executable, '-m', 'dlgp_cbf_ros.launch_all', *arguments],
                                capture_output=True, text=True, timeout=timeout,
                                preexec_fn=die_with_parent)
        return result.returncode, result.stderr
    handle, log_path = tempfile.mkstemp(prefix='launch_all_', suffix='.log')
    os.close(handle)
    caller_alive, held_by_caller = _CONTEXT.Pipe(duplex=False)
    returned = _CONTEXT.Value('q', NOT_RETURNED, lock=False)
    try:
        process = _CONTEXT.Process(target=_forked_run, name='launch_all',
                                   args=(entry, arguments, log_path, dict(os.environ),
                                         os.getcwd(), caller_alive, returned))
        process.start()
        caller_alive.close()
        process.join(timeout)
        if process.exitcode is None:
            process.kill()
            process.join()
            raise subprocess.TimeoutExpired(['launch_all', *arguments], timeout)
        output = Path(log_path).read_text(errors='replace')
        if returned.value != NOT_RETURNED and returned.value != process.exitcode:
            output += (f'launch_all: main returned {returned.value}, then its process exited '
                       f'with {process.exitcode} while shutting down\n')
        return process.exitcode, output
    finally:
        held_by_caller.close()
        os.unlink(log_path)


def _forked_run(entry, arguments, log_path, environment, working_directory, caller_alive,
                returned):
    """Body of a forked run: the caller's environment and directory, output into ``log_path``.

    ``returned`` receives the exit code ``entry`` returned, so that the caller can tell a
    failure of the shutdown after it (the exception of a shutdown that is not an ``Exception``
    leaves multiprocessing's forked child with exit code 1 and no message).
    """
    die_with_caller(caller_alive)
    os.environ.clear()
    os.environ.update(environment)
    os.chdir(working_directory)
    log = os.open(log_path, os.O_WRONLY | os.O_APPEND)
    for stream in (1, 2):
        os.dup2(log, stream)
    os.close(log)
    module, function = entry.split(':')
    code = getattr(importlib.import_module(module), function)(arguments)
    returned.value = 0 if code is None else int(code)
    sys.exit(code)
