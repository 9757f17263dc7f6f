"""The batch command for the PyPI bpy module: ``python tools/painanim_batch.py bake ...``.

Same arguments and exit codes as ``blender -c painanim bake ...`` (it calls the same
function); the extension is enabled from this checkout in a throw-away user directory.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import blender_env  # noqa: E402  (before bpy)


def main(argv=None) -> int:
    blender_env.enable()
    cli = blender_env.sub("operators.cli")
    code = cli.cli_main(sys.argv[1:] if argv is None else argv)
    blender_env.disable()
    return code


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # bpy 4.5 can hang at interpreter exit; everything is saved and unregistered.
    os._exit(code)
