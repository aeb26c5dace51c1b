"""A dataset folder (SPEC 3): ``dataset.yaml`` listing clips with split and category, ``clips/<id>/``
(the layout: :mod:`fwstab.data.cache`)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fwstab.data.cache import cache_dir, clip_dir, dataset_file
from fwstab.data.clip import Clip
from fwstab.errors import InputError
from fwstab.io.safety import check_name, load_yaml

SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class ClipEntry:
    id: str
    split: str = "train"
    category: str = "unknown"


@dataclass(frozen=True)
class Dataset:
    root: Path
    name: str
    entries: tuple[ClipEntry, ...]
    info: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def load(cls, root: str | os.PathLike[str]) -> Dataset:
        root = Path(root)
        p = dataset_file(root)
        if not p.exists():
            raise InputError(p, "dataset.yaml not found (is this a dataset folder?)")
        d = load_yaml(p) or {}
        if not isinstance(d, dict):
            raise InputError(p, "dataset.yaml must be a mapping (name, clips, ...)")
        entries: list[ClipEntry] = []
        seen: set[str] = set()
        for i, c in enumerate(d.pop("clips", None) or []):
            if not isinstance(c, dict) or "id" not in c:
                raise InputError(p, f"clips[{i}] must be a mapping with an 'id'")
            cid = check_name(c["id"], p)
            split = c.get("split", "train")
            if split not in SPLITS:
                raise InputError(p, f"clip {c['id']!r}: unknown split {split!r} (use {', '.join(SPLITS)})")
            if cid in seen:
                raise InputError(p, f"clip id {cid!r} is listed twice")
            seen.add(cid)
            if not clip_dir(root, cid).is_dir():
                raise InputError(clip_dir(root, cid), "clip listed in dataset.yaml is missing")
            entries.append(ClipEntry(cid, split, str(c.get("category", "unknown"))))
        return cls(root, str(d.pop("name", root.name)), tuple(entries), d)

    def ids(self, split: str | None = None) -> list[str]:
        return [e.id for e in self.entries if split is None or e.split == split]

    def clip(self, clip_id: str) -> Clip:
        return Clip.load(clip_dir(self.root, clip_id))

    def clips(self, split: str | None = None) -> list[Clip]:
        return [self.clip(i) for i in self.ids(split)]

    @property
    def cache_dir(self) -> Path:
        return cache_dir(self.root)


def write_dataset_yaml(root: str | os.PathLike[str], name: str, entries: list[ClipEntry], **info: Any) -> None:
    from fwstab.io.atomic import write_text_atomic

    d: dict[str, Any] = {"name": name, **info}
    d["clips"] = [{"id": e.id, "split": e.split, "category": e.category} for e in entries]
    write_text_atomic(dataset_file(root), yaml.safe_dump(d, sort_keys=False))
