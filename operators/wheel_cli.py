"""Footfall's command line under the bpy wheel (a Python that imports bpy; no Blender binary).

    python -P <repository folder>/footfall/operators/wheel_cli.py COMMAND ...

It enables the Footfall this file belongs to, from the extension repository folder it is in,
the way Blender enables an extension, runs ``operators.cli.execute`` and exits with its code.
That folder is an installed extension's repository (``extensions/user_default``), or the
folder a checkout is linked into (``tools/footfall_cli.py``). A ``batch`` under the wheel
starts each child with this file, so the children run the very Footfall the batch runs, with no
source tree needed.

This file runs as a script, not as a module of its package: the package can be imported only
once bpy knows its repository. (``-P`` keeps ``operators/`` off the module path.)
"""

from __future__ import annotations

import os
import pathlib
import sys

# The package this file is in, and the extension repository folder that holds it; not
# resolved, so that a checkout linked into a folder stays in that folder.
PACKAGE_FOLDER = pathlib.Path(__file__).absolute().parent.parent
# The module name the repository gets here (bl_ext.<name>), in a Blender whose preferences do
# not know it: the process's own.
REPOSITORY = "footfall_wheel"
NO_BPY = (
    "footfall: error: this Python ({version}, {executable}) cannot import bpy ({error}): run "
    "Footfall with the Python of a bpy environment (bpy wheels need Python 3.11 for Blender "
    "4.2 to 5.0, 3.13 from 5.1; `make demo` sets one up in .venv/bpy-<version>/), or with "
    "Blender: blender --background --command footfall ..."
)


def enable(folder: pathlib.Path, repository: str, package: str = "footfall"):
    """Enable the extension ``package`` of repository folder ``folder`` as
    ``bl_ext.<repository>.<package>`` (or under the module name the preferences give that
    folder); returns the enabled package."""
    import addon_utils
    import bpy

    repos = bpy.context.preferences.extensions.repos
    # A folder the preferences know already (an installed extension's repository, such as
    # user_default) keeps its module name: the package is the one Blender would enable.
    known = next(
        (repo.module for repo in repos if repo.enabled and _same_folder(repo.directory, folder)), None
    )
    repository = known or repository
    module = f"bl_ext.{repository}.{package}"
    if module in sys.modules and module in bpy.context.preferences.addons:
        return sys.modules[module]
    if known is None and not any(repo.module == repository for repo in repos):
        repos.new(name=repository, module=repository, custom_directory=str(folder), source='USER')

    def fail(error):
        raise error

    addon_utils.enable(module, default_set=True, handle_error=fail)
    return sys.modules[module]


def _same_folder(a, b) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist
        return False


def disable(package) -> None:
    """Unregister everything before the interpreter exits (bpy 4.2 crashes otherwise)."""
    import addon_utils

    addon_utils.disable(package.__name__, default_set=True)


def _console_module():
    """Footfall's ``operators/console.py``, loaded from its file: it imports no bpy, and the
    package cannot be imported yet."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "footfall_wheel_console", PACKAGE_FOLDER / "operators" / "console.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: list[str]) -> int:
    try:
        # Importing bpy prints already (5.3's colour management logs its config on stdout):
        # kept back like the rest of Blender's output, unless the command is verbose.
        with _console_module().blender_output_kept_back("--verbose" in argv):
            import bpy  # noqa: F401  (Footfall needs it; nothing else here does yet)
    except ImportError as error:
        print(NO_BPY.format(version=sys.version.split()[0], executable=sys.executable,
                            error=error), file=sys.stderr, flush=True)
        return 1
    try:
        footfall = enable(PACKAGE_FOLDER.parent, REPOSITORY, PACKAGE_FOLDER.name)
        try:
            return footfall.operators.cli.execute(argv)
        finally:
            disable(footfall)
    except KeyboardInterrupt:  # before or after the command, which handles its own
        print("footfall: error: interrupted", file=sys.stderr, flush=True)
        return 130


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
