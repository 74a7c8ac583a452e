"""Package data files and new file names.

Where a package's installed data files are (config/, ...), with the source tree as fallback;
and new file names that never replace a file.
"""
from __future__ import annotations

import pathlib


def package_file(package: str, relative: str, source_root) -> pathlib.Path:
    """The path of a package's data file: installed if there, else in the source tree.

    That is share/<package>/<relative> of the installed package when it exists there, else
    <source_root>/<relative> (plain Python on the source tree, without the ament index).
    """
    try:
        from ament_index_python.packages import get_package_share_directory
        path = pathlib.Path(get_package_share_directory(package)) / relative
        if path.exists():
            return path
    except Exception:  # no ament index / package not installed: the source tree
        pass
    return pathlib.Path(source_root) / relative


def free_path(path) -> pathlib.Path:
    """``path`` if no file is there, else ``<stem>-2<suffix>``, ``-3``, ...: a name that overwrites nothing.

    Args:
        path: the preferred file path.

    Returns:
        The first of those names that does not exist.
    """
    path = pathlib.Path(path)
    k, out = 1, path
    while out.exists():
        k += 1
        out = path.with_name(f"{path.stem}-{k}{path.suffix}")
    return out
