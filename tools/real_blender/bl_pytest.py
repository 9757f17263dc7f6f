"""Run pytest inside real Blender: ``blender -b --python bl_pytest.py -- <pytest args>``.

The tests in tests/real_blender need Blender's own Python 3.14 (with bpy, the installed
extension and Debian's numpy 2) so pytest runs in the Blender process; its exit status
becomes Blender's (``sys.exit`` in a ``--python`` script sets the process's exit code).
"""

import sys

import pytest

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
code = pytest.main(["-p", "no:cacheprovider", *argv])
sys.stdout.flush()
sys.stderr.flush()
sys.exit(int(code))
