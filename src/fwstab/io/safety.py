"""Rules that keep a run from touching what the user owns (README "Security and safety").

- **Names, not paths**: a clip id from ``dataset.yaml`` (or a config) is a plain name matching
  :data:`NAME_PATTERN` (letters, digits, ``.``, ``_``, ``-``; not ``.`` or ``..``); every path built from one
  is checked to lie inside its root (:func:`child`).
- **An output is never an input**: :func:`check_not_inputs` compares each output with each input by resolved
  path and by inode (hard links), and refuses an output folder that holds an input.
- **Writes stay inside their root**: a folder the project writes into a dataset (its cache, a clip's
  ``meta.yaml``) must resolve inside the dataset root (:func:`check_inside`): a symbolic link that leads out of
  it is refused, so a crafted dataset cannot make a run write elsewhere; a clip's ``meta.yaml`` names its video
  as a file inside the clip folder (:func:`check_member`).
- **Video outputs have a video extension** the encoder writes (:data:`VIDEO_SUFFIXES`).
- **YAML without bombs**: the project's YAML files (``dataset.yaml``, ``meta.yaml``, caches) are read by
  :func:`load_yaml`: safe types only, at most :data:`YAML_MAX_ALIASES` alias uses and :data:`YAML_MAX_DEPTH`
  levels of nesting (a few hundred bytes of nested aliases would otherwise expand to gigabytes downstream).

Everything raises :class:`~fwstab.errors.InputError` (one ``error:`` line in the apps) before anything is
written.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from fwstab.errors import InputError

NAME_PATTERN = re.compile(r"[A-Za-z0-9._-]+")
VIDEO_SUFFIXES = (".mp4", ".mov", ".m4v", ".mkv")

PathLike = str | os.PathLike[str]


def check_name(name: object, where: PathLike | None, what: str = "clip id") -> str:
    """``name`` as a str when it is a plain name (see the module docstring), else an :class:`InputError`
    naming ``where`` (the file the name came from)."""
    s = str(name)
    if not isinstance(name, str | int) or not NAME_PATTERN.fullmatch(s) or s in (".", ".."):
        raise InputError(
            where, f"{what} {s!r} is not a plain name (use letters, digits, '.', '_' and '-'; not '.' or '..')"
        )
    return s


def child(root: PathLike, name: str, where: PathLike | None = None, what: str = "clip id") -> Path:
    """``root / name`` for a plain ``name`` (:func:`check_name`), checked to lie directly inside ``root``."""
    check_name(name, where, what)
    p = Path(root) / name
    if os.path.normpath(p.parent) != os.path.normpath(Path(root)):  # cannot happen for a plain name
        raise InputError(where, f"{what} {name!r} leads outside {root}")
    return p


def _same(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _holds(folder: Path, p: Path) -> bool:
    """Whether ``p`` lies (after resolving links) inside ``folder``."""
    f, q = folder.resolve(), p.resolve()
    return f == q or f in q.parents


def check_inside(path: PathLike, root: PathLike, what: str = "output") -> Path:
    """``path``'s real location (symbolic links resolved) when it lies inside ``root``'s, else an
    :class:`InputError` naming ``path``: a link on the way leads out of the root."""
    real, base = Path(path).resolve(), Path(root).resolve()
    if real != base and base not in real.parents:
        raise InputError(
            path,
            f"{what} resolves to {real}, outside {base} (a symbolic link leads out of it): refusing to write there",
        )
    return real


def check_member(folder: PathLike, name: object, where: PathLike, what: str = "video") -> Path:
    """``folder / name`` when ``name`` is one file name (no separator, not ``.`` / ``..``, not absolute) whose
    real location is inside ``folder``, else an :class:`InputError` naming ``where``."""
    s = str(name)
    if not isinstance(name, str) or not s or s in (".", "..") or "/" in s or "\\" in s or "\x00" in s:
        raise InputError(where, f"{what} {s!r} must be the name of a file inside the clip folder")
    p = Path(folder) / s
    real, base = p.resolve(), Path(folder).resolve()
    if base not in real.parents:
        raise InputError(where, f"{what} {s!r} resolves to {real}, outside the clip folder: refused")
    return p


def check_not_inputs(outputs: Iterable[PathLike | None], inputs: Iterable[PathLike | None]) -> None:
    """Refuse any output that is one of ``inputs`` (same resolved path or same inode: hard links, symlinks)
    or, for an output folder, one that holds an input. ``None`` entries are skipped."""
    ins = [Path(i) for i in inputs if i is not None]
    for o in outputs:
        if o is None:
            continue
        o = Path(o)
        for i in ins:
            if _same(o, i):
                raise InputError(o, f"the output would replace an input of this run ({i}): choose another output")
            if (o.is_dir() or not o.suffix) and o.exists() and _holds(o, i):
                raise InputError(o, f"the output folder holds an input of this run ({i}): choose another output")


def inputs_in_folder(folder: PathLike) -> list[Path]:
    """Every file under ``folder`` (recursively, links not followed): a clip folder's files are all inputs."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    out = []
    for dirpath, _dirs, files in os.walk(folder):
        out += [Path(dirpath) / f for f in files]
    return out


def check_video_suffix(path: PathLike, key: str = "out") -> None:
    """``path`` must end in one of :data:`VIDEO_SUFFIXES`."""
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise InputError(
            path,
            f"{key}= must be a video file ({', '.join(VIDEO_SUFFIXES)}), got "
            + (f"a {suffix!r} name" if suffix else "no extension"),
        )


def read_text(path: PathLike, encoding: str = "utf-8") -> str:
    """The text of ``path``; undecodable bytes or an unreadable file become one :class:`InputError` line."""
    try:
        return Path(path).read_text(encoding=encoding)
    except UnicodeDecodeError as err:
        raise InputError(path, f"not a text file (undecodable bytes at offset {err.start})") from None
    except IsADirectoryError:
        raise InputError(path, "is a folder, a file was expected") from None
    except OSError as err:
        raise InputError(path, f"cannot read it ({err.strerror or err})") from None


#: limits of :func:`load_yaml`: alias uses (``*name``) and nesting depth
YAML_MAX_ALIASES, YAML_MAX_DEPTH = 32, 64


def load_yaml(path: PathLike, text: str | None = None) -> Any:
    """The YAML document of ``path`` (or ``text``, read from it otherwise) with :func:`yaml.safe_load`'s types;
    more than :data:`YAML_MAX_ALIASES` aliases, nesting deeper than :data:`YAML_MAX_DEPTH`, or invalid YAML is
    one :class:`InputError` naming ``path``."""
    import yaml

    class Limited(yaml.SafeLoader):
        aliases = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.AliasEvent):
                self.aliases += 1
                if self.aliases > YAML_MAX_ALIASES:
                    raise InputError(path, f"more than {YAML_MAX_ALIASES} YAML aliases: refused (a YAML bomb?)")
            self.depth = getattr(self, "depth", 0) + 1
            try:
                if self.depth > YAML_MAX_DEPTH:
                    raise InputError(path, f"YAML nested deeper than {YAML_MAX_DEPTH} levels: refused")
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

    text = read_text(path) if text is None else text
    loader = Limited(text)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as err:
        raise InputError(path, f"invalid YAML ({str(err).splitlines()[0]})") from None
    finally:
        loader.dispose()


def loadtxt_problem(err: ValueError) -> str:
    """numpy's ``loadtxt`` error, first sentence only (not its hints about ``usecols`` / ``dtype``)."""
    msg = " ".join(str(err).split())
    for cut in (" To ", "; use ", " Consider "):
        if cut in msg:
            msg = msg[: msg.index(cut)]
    return msg.rstrip(". ")


def unreadable(path: PathLike, err: OSError | UnicodeDecodeError, what: str = "file") -> InputError:
    """The one-line error for a ``what`` that cannot be read (undecodable bytes, permissions, ...)."""
    if isinstance(err, UnicodeDecodeError):
        return InputError(path, f"unreadable {what} (undecodable bytes at offset {err.start}: not a text file)")
    return InputError(path, f"unreadable {what} ({err.strerror or err})")
