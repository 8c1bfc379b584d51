"""``python -m tiltquad_drake COMMAND [ARGS]``: the ``tiltquad`` command, for an environment
that has the package but not its console script."""

from tiltquad_drake.core.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
