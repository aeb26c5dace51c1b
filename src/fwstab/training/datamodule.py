"""LightningDataModule over a prepared dataset: windows of frames, flow, IMU and paths (see
:mod:`fwstab.training.windows`).

Splits come from ``dataset.yaml``; with ``folds > 1`` the training clips are split into that many folds
(scikit-learn ``KFold``, shuffled by ``seed``) and fold ``fold`` becomes the validation set (the paper used
8-fold cross-validation), the dataset's own val clips are then not used. ``extra`` datasets (``(root, cache)``
pairs, the train app's ``extra_data``) add their ``train`` clips to the training split (e.g. clips with sensor
faults beside the clean ones).

``repair = True`` (``loader.repair``): each clip's gyro is first repaired from its video exactly as ``fwstab
stabilize`` repairs it before a method plans (:func:`fwstab.motion.repair_source.repair_source`, at the
preparation's sync offset), and the windows carry the repaired spans (``repaired``): the network trains on the
real path it will see at inference. A clean log comes back untouched.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import lightning as L
import torch
from sklearn.model_selection import KFold

from fwstab.data.cache import dataset_file, prepared_clip_dir
from fwstab.data.clip import Clip
from fwstab.data.dataset import Dataset
from fwstab.errors import InputError
from fwstab.geometry.camera import CameraModel
from fwstab.motion.prepare import PreparedClip
from fwstab.training.windows import ClipWindows, WindowConfig, WindowDataset, read_prepare_info, shared_camera


@dataclass(frozen=True)
class LoaderConfig:
    batch_size: int = 4
    num_workers: int = 0
    folds: int = 1
    fold: int = 0
    seed: int = 0
    repair: bool = False  # repair each clip's gyro from its video first (module docstring)


class EpochShuffleSampler(torch.utils.data.Sampler[int]):
    """A permutation drawn from ``(seed, epoch)``. The epoch is ``epoch_fn()`` when given — the DataModule
    passes ``global_step // batches_per_epoch``, which a resumed run restores exactly (Lightning's own epoch
    counter runs one ahead after resuming from an epoch-boundary checkpoint) — else what :meth:`set_epoch`
    was told. So a resumed run sees exactly the batches the uninterrupted run saw."""

    def __init__(self, n: int, seed: int, epoch_fn=None) -> None:
        self.n, self.seed, self.epoch, self.epoch_fn = n, seed, 0, epoch_fn

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __iter__(self):
        epoch = self.epoch if self.epoch_fn is None else self.epoch_fn()
        g = torch.Generator().manual_seed(self.seed * 100_003 + epoch)
        return iter(torch.randperm(self.n, generator=g).tolist())

    def __len__(self) -> int:
        return self.n


Spans = tuple[tuple[float, float], ...]


def repaired_clip(clip: Clip, prep: PreparedClip) -> tuple[Clip, Spans, Spans]:
    """``(clip, repaired, unrepaired)``: ``clip`` with its gyro repaired from its video at the preparation's sync
    offset (its cached ``imu()`` replaced), the video-clock spans repaired and those the repair could not vouch
    for; the clip itself and no spans for a clean log."""
    from fwstab.data.source import load_source
    from fwstab.motion.repair_source import repair_source

    sync = prep.sync() or {}
    src = load_source(clip.dir, time_offset=float(sync.get("offset", clip.meta.time_offset)))
    fixed, report = repair_source(src)
    if fixed is src:
        return clip, (), ()
    spans = [tuple((float(s.t0), float(s.t1)) for s in report.spans if s.repaired is ok) for ok in (True, False)]
    return fixed.clip, spans[0], spans[1]


class WindowDataModule(L.LightningDataModule):
    def __init__(
        self,
        root: str | Path,
        cache: str | Path,
        window: WindowConfig,
        loader: LoaderConfig,
        extra: list[tuple[str | Path, str | Path]] | tuple = (),
    ) -> None:
        super().__init__()
        self.root, self.cache = Path(root), Path(cache)
        self.window_cfg, self.loader_cfg = window, loader
        self.ds = Dataset.load(self.root)
        self._sets: dict[str, WindowDataset] = {}
        self.split_ids = self._split_ids()
        self.extra = [(Dataset.load(Path(r)), Path(c)) for r, c in extra]
        for ds, _ in self.extra:
            if not ds.ids("train"):
                raise InputError(dataset_file(ds.root), "an extra training dataset has no train clips")
        clips = [self.ds.clip(i) for ids in self.split_ids.values() for i in ids]
        clips += [ds.clip(i) for ds, _ in self.extra for i in ds.ids("train")]
        if not clips:
            raise InputError(dataset_file(self.root), "no clips to train on")
        info = read_prepare_info(prepared_clip_dir(self.cache, clips[0].id))
        self.flow_size = tuple(info["store_size"])
        self.frames_size = tuple(info["frames_size"])
        self.flow_camera: CameraModel = shared_camera(clips, self.flow_size, self.root)
        self.frame_camera: CameraModel = shared_camera(clips, self.frames_size, self.root)

    def _split_ids(self) -> dict[str, list[str]]:
        lc = self.loader_cfg
        train, val, test = self.ds.ids("train"), self.ds.ids("val"), self.ds.ids("test")
        if lc.folds > 1:
            if len(train) < lc.folds:
                raise InputError(self.root, f"{lc.folds}-fold cross-validation needs >= {lc.folds} training clips")
            if not 0 <= lc.fold < lc.folds:
                raise InputError(None, f"fold must be in [0, {lc.folds}), got {lc.fold}")
            tr, va = list(KFold(lc.folds, shuffle=True, random_state=lc.seed).split(train))[lc.fold]
            train, val = [train[i] for i in tr], [train[i] for i in va]
        return {"train": train, "val": val, "test": test}

    def dataset(self, split: str) -> WindowDataset:
        if split not in self._sets:
            items = [(self.ds, self.cache, cid) for cid in self.split_ids[split]]
            if split == "train":
                items += [(ds, cache, cid) for ds, cache in self.extra for cid in ds.ids("train")]
            windows = []
            for ds, cache, cid in items:
                d = prepared_clip_dir(cache, cid)
                if not (d / "source.yaml").exists():
                    raise InputError(d, "clip is not prepared (run fwstab prepare first)")
                clip, prep, spans = ds.clip(cid), PreparedClip(d), ((), ())
                if self.loader_cfg.repair:
                    clip, *spans = repaired_clip(clip, prep)
                windows.append(ClipWindows(clip, prep, self.window_cfg, *spans))
            self._sets[split] = WindowDataset(windows)
        return self._sets[split]

    def _loader(self, split: str, shuffle: bool) -> torch.utils.data.DataLoader:
        ds = self.dataset(split)
        if len(ds) == 0:
            raise InputError(self.root, f"split {split!r} has no windows of {self.window_cfg.length + 1} frames")
        return torch.utils.data.DataLoader(
            ds,
            batch_size=self.loader_cfg.batch_size,
            sampler=EpochShuffleSampler(len(ds), self.loader_cfg.seed, self._epoch_from_step(len(ds)))
            if shuffle
            else None,
            drop_last=shuffle and len(ds) >= self.loader_cfg.batch_size,
            num_workers=self.loader_cfg.num_workers,
            persistent_workers=self.loader_cfg.num_workers > 0,
        )

    def _epoch_from_step(self, n: int):
        bs = self.loader_cfg.batch_size
        per_epoch = max(1, n // bs if n >= bs else 1)

        def fn() -> int:
            trainer = getattr(self, "trainer", None)
            return 0 if trainer is None else int(trainer.global_step) // per_epoch

        return fn

    def train_dataloader(self):
        return self._loader("train", True)

    def val_dataloader(self):
        return self._loader("val", False)

    def test_dataloader(self):
        return self._loader("test", False)
