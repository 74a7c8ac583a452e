"""Where a package's installed data files are (config/, ...), with the source tree as fallback."""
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
