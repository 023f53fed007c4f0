"""``sb3_core.zoo.train`` killed with SIGKILL at the K-th call of a named function, for the fault-injection test.

    python tests/kill_at.py replace:7 --algo coresac --env ... -f logs

``NAME:K``: the K-th call of a Python function of that name (``evaluate_policy``: an evaluation; ``gradient_update``: a
CoReSAC update; ``save_trained_model``: rl_zoo3's final save) or of a builtin named ``module.name`` (``posix.replace``
is ``os.replace``, the rename that ends every atomic write; ``posix.fsync`` the flush before it).
``NAME@CALLER:K`` counts only the calls made from the function ``CALLER`` (``posix.replace@_atomic_write``: the
renames of checkpoint files; ``posix.replace@_move_evaluations``: those of ``evaluations.npz``). The process dies there as it would from ``kill -9``, with no handler run.
``NAME:K/SIGTERM`` (or ``/SIGINT``, Ctrl-C) sends that signal there instead: the run's handlers run, as they do when
a scheduler preempts it or a user presses Ctrl-C at that moment.
"""

from __future__ import annotations

import os
import signal
import sys


def main() -> None:
    moment, _, signame = sys.argv[1].partition("/")
    signum = getattr(signal, signame) if signame else signal.SIGKILL
    target, count = moment.rsplit(":", 1)
    target, _, caller = target.partition("@")
    seen = 0

    def profile(frame, event, arg):  # type: ignore[no-untyped-def]
        nonlocal seen
        if event == "call":
            name = frame.f_code.co_name
        elif event == "c_call":
            name = f"{getattr(arg, '__module__', None)}.{getattr(arg, '__name__', '')}"
        else:
            return
        if name == target and (
            not caller
            or (frame.f_code.co_name if event == "c_call" else frame.f_back and frame.f_back.f_code.co_name) == caller
        ):
            seen += 1
            if seen == int(count):
                os.kill(os.getpid(), signum)

    sys.setprofile(profile)
    from sb3_core.zoo import train

    train.main(sys.argv[2:])


if __name__ == "__main__":
    main()
