"""The in-window file browser's model: one directory's folders and matching files; GL-free.

The panel draws it (``Panel._browser``). imgui-bundle's ImFileDialog cannot be
used here: it asserts unless a texture-creation callback is set, which only
hello_imgui's own runner does and Python cannot; portable-file-dialogs needs
zenity or kdialog, which many machines lack. So the browser is imgui widgets
over this listing, the same on every machine.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

OPEN_EXTENSIONS = (".asf", ".amc", ".bvh")
"""What the Open dialog lists: skeletons and motions (any case)."""
TARGET_EXTENSIONS = (".bvh", ".asf")
"""What the Retarget... dialog lists: skeletons only."""


@dataclass(frozen=True)
class Listing:
    """One directory, as the browser shows it.

    Attributes:
        directory: The directory, absolute.
        folders: Sub-directories' names, sorted case-insensitively (hidden ones left out).
        files: Names of files with one of the extensions, sorted the same way.
        error: Why the directory could not be read, or None.
    """

    directory: Path
    folders: tuple[str, ...]
    files: tuple[str, ...]
    error: str | None = None

    @property
    def parent(self) -> Path:
        """The directory above (the directory itself at the file system's root)."""
        return self.directory.parent


def list_directory(directory: str | Path, extensions: tuple[str, ...] = OPEN_EXTENSIONS) -> Listing:
    """The folders and the files ending in one of ``extensions`` (case-insensitive) in ``directory``.

    Never raises: a directory that cannot be read gives an empty listing with ``error`` set.
    """
    where = Path(os.path.expanduser(str(directory))).absolute()
    folders: list[str] = []
    files: list[str] = []
    try:
        with os.scandir(where) as entries:
            for e in entries:
                if e.name.startswith("."):
                    continue
                try:
                    if e.is_dir():
                        folders.append(e.name)
                    elif e.is_file() and os.path.splitext(e.name)[1].lower() in extensions:
                        files.append(e.name)
                except OSError:  # a broken link or an entry that vanished
                    continue
    except OSError as e:
        return Listing(where, (), (), f"cannot read {where}: {e.strerror or e}")
    return Listing(where, tuple(sorted(folders, key=str.lower)), tuple(sorted(files, key=str.lower)))
