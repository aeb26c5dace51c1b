"""Where things live in a dataset folder (SPEC 3), stated once.

```
<root>/dataset.yaml                  the index: name, clips with split and category (fwstab.data.dataset)
<root>/clips/<id>/                   one clip (fwstab.data.clip)
<root>/cache/                        derived data, keyed by what produced it
<root>/cache/prepare-<key>/<id>/     the motion preparation of one clip (fwstab.motion.prepare)
```

A clip folder belongs to a dataset exactly when its parent folder is named ``clips``; the dataset root is
then the grandparent (:func:`dataset_root_of`). Only such a clip has a shared prepare cache: a clip anywhere
else (a single imported clip, a stabilize input) has none. Nothing here touches the disk except
:func:`prepared_files`, which lists what exists.
"""

from __future__ import annotations

import os
from pathlib import Path

from fwstab.io.safety import check_inside, child

DATASET_FILE = "dataset.yaml"
CLIPS = "clips"
CACHE = "cache"
PREPARE_PREFIX = "prepare-"


def dataset_file(root: str | os.PathLike[str]) -> Path:
    """``<root>/dataset.yaml``."""
    return Path(root) / DATASET_FILE


def clips_dir(root: str | os.PathLike[str]) -> Path:
    """``<root>/clips``: the folder of a dataset's clip folders."""
    return Path(root) / CLIPS


def clip_dir(root: str | os.PathLike[str], clip_id: str) -> Path:
    """``<root>/clips/<clip_id>``; ``clip_id`` must be a plain name (:func:`fwstab.io.safety.check_name`)."""
    return child(clips_dir(root), clip_id)


def cache_dir(root: str | os.PathLike[str]) -> Path:
    """``<root>/cache``: everything derived from the clips."""
    return Path(root) / CACHE


def prepared_dir(root: str | os.PathLike[str], key: str) -> Path:
    """``<root>/cache/prepare-<key>``: the prepare cache of one parameter set (``key`` from
    :func:`fwstab.motion.prepare.cache_key`)."""
    cache = cache_dir(root)
    if cache.exists() or cache.is_symlink():  # a crafted dataset must not make a run write elsewhere
        check_inside(cache, root, "the cache folder")
    return cache / f"{PREPARE_PREFIX}{key}"


def prepared_clip_dir(prepared: str | os.PathLike[str], clip_id: str) -> Path:
    """``<prepared>/<clip_id>``: one clip's folder in the prepare cache ``prepared`` (a :func:`prepared_dir`)."""
    return child(prepared, clip_id)


def dataset_root_of(folder: str | os.PathLike[str]) -> Path | None:
    """The dataset root of the clip folder ``folder`` (its grandparent) when it lies in a ``clips`` folder,
    else None (the clip is not part of a dataset)."""
    folder = Path(folder)
    return folder.parent.parent if folder.parent.name == CLIPS else None


def prepared_files(folder: str | os.PathLike[str], name: str) -> list[Path]:
    """Every existing ``<root>/cache/prepare-*/<id>/<name>`` of the clip folder ``folder`` (all prepare keys),
    sorted by path; empty when the clip is not part of a dataset (see :func:`dataset_root_of`)."""
    folder = Path(folder)
    root = dataset_root_of(folder)
    if root is None:
        return []
    return sorted(cache_dir(root).glob(f"{PREPARE_PREFIX}*/{folder.name}/{name}"))
