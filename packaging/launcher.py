"""Entry point of the desktop bundle: the ``vdub-studio`` command, frozen by PyInstaller.

``freeze_support`` first: the editor runs its jobs in spawned child processes,
which in a bundle start this same executable. ``--gui-screenshot PROJECT OUT.png``
(not a command of ``vdub-studio``) runs ``vdub_studio.gui.screenshot``, which a
bundle cannot reach with ``python -m``.
"""

import multiprocessing
import sys

if __name__ == "__main__":
    multiprocessing.freeze_support()
    if sys.argv[1:2] == ["--gui-screenshot"]:  # the bundle's smoke test: a real window, saved as PNG
        from vdub_studio.gui.screenshot import main as screenshot

        sys.exit(screenshot(sys.argv[2:]))
    from vdub_studio.cli.main import main

    sys.exit(main())
