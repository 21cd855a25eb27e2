"""Entry functions for test_launcher_warm.py: forked runs whose shutdown fails after main."""

import os
import signal
import sys
import threading
import time


def exit_during_shutdown(arguments):
    """Return 0; then, while the interpreter waits for a thread, a signal handler exits with 1.

    The shutdown of a forked child then raises SystemExit, which is not an Exception:
    multiprocessing's forked child ends with exit code 1 and writes nothing.
    """
    signal.signal(signal.SIGUSR1, lambda *_: sys.exit(1))

    def signal_later():
        time.sleep(0.5)
        os.kill(os.getpid(), signal.SIGUSR1)
        time.sleep(0.5)

    threading.Thread(target=signal_later, name='signal_later').start()
    return 0
