"""Entry point for scripts run by stock YADE (``yade-double -n -x script.py args``).

yade-double runs a script with exec (``__file__`` is the launcher), and its own shutdown can
swallow the script's exit status; ``run_main`` makes the process exit with main's status, after
printing any traceback.
"""
import os
import sys
import traceback


def run_main(main, argv=None):
    try:
        code = main(sys.argv[1:] if argv is None else argv) or 0
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    except BaseException:
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
