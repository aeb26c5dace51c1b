# fwstab: `make run` (the main job on the embedded default) and `make test` (the default test suite).
# Each target first sets up .venv (torch==2.13.0 CPU is installed first and pinned; see README).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | sha1sum | cut -c1-12)

.PHONY: venv run test test-slow test-all lint report report-real report-footage report-robustness report-live notebook clean \
	train-full train-online

venv: $(STAMP)

$(STAMP): pyproject.toml setup.py src/fwstab/warp/_kernel.c
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev]'
	$(BIN)/python -m compileall -q src/fwstab  # the editable source's bytecode, also where PYTHONDONTWRITEBYTECODE is set
	rm -f $(VENV)/.installed-* && touch $@

## The main job on the embedded default: train the fusion network (synthesizing and preparing the default
## dataset first when data/synth-train does not exist); it ends with the model before / after training beside
## gyroflow_default and plain3d on the val and test clips.
run: venv
	$(BIN)/fwstab train

## The shipped weights (src/fwstab/weights/full.ckpt + full.yaml): the default (offline) model trained on a
## larger embedded dataset (32 train clips of 4 s, data seed 0, the same 2 val clips) at steps_scale=0.3 (the
## paper's 3-stage shape, 300 iterations: longer schedules scored no better on validation,
## docs/research/training-schedule.md), then exported weights-only; about ten minutes on two cores.
TRAIN_FULL := default_data.out=data/synth-train32 default_data.name=synth-train32 \
  'default_data.splits={train: 32, val: 2, test: 0}' default_data.seed=0 seed=0 steps_scale=0.3
train-full: venv
	OMP_NUM_THREADS=1 $(BIN)/fwstab train $(TRAIN_FULL) +out_dir=outputs/train-full
	$(BIN)/fwstab export-weights ckpt=outputs/train-full/checkpoints/last.ckpt \
	  out=src/fwstab/weights/full.ckpt '+provenance.command="make train-full"' \
	  +provenance.commit=$$(git rev-parse --short HEAD) +provenance.torch_threads=1

## The shipped online weights (src/fwstab/weights/online.ckpt + online.yaml, `fwstab live method=model`): the
## same recipe and data as train-full with the online variant (conf/variant/online.yaml: the causal prior and
## bank with a 3-frame look-ahead, causal attention, a causal LSTM fed steps t..t+2), exported weights-only;
## about ten minutes on two cores.
train-online: venv
	OMP_NUM_THREADS=1 $(BIN)/fwstab train $(TRAIN_FULL) +variant=online +out_dir=outputs/train-online
	$(BIN)/fwstab export-weights ckpt=outputs/train-online/checkpoints/last.ckpt \
	  out=src/fwstab/weights/online.ckpt '+provenance.command="make train-online"' \
	  +provenance.commit=$$(git rev-parse --short HEAD) +provenance.torch_threads=1

## Default test suite (slow tests excluded), after the lint; `.ci/run` calls exactly this.
test: venv lint
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n 2

## Slow tests only (long synthetic clips, real-data end-to-end runs).
test-slow: venv
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -m slow

## The committed benchmark report (reports/benchmark/): every method + the model and its ablations over the
## synthetic test split (trains the models when outputs/benchmark/models has none; ~30 min on 2 cores).
report: venv
	$(BIN)/fwstab benchmark

## The same on the shared real clips (../shared/data/real: GoPro Karma, phone), imported into data/real first.
REAL := ../shared/data/real
report-real: venv
	test -d data/real/clips/karma || $(BIN)/fwstab import import_format=telemetry \
	  video=$(REAL)/gopro-karma/karma.mp4 'lens={model: fisheye, fx: 300, fy: 300, cx: 426.5, cy: 239.5, dist: [0, 0, 0, 0]}' \
	  out=data/real/clips/karma category=open_space
	test -d data/real/clips/phone || $(BIN)/fwstab import import_format=csv imu=$(REAL)/phone-lhaippp/gyro.csv \
	  video=$(REAL)/phone-lhaippp/video.mp4 import_format.frames=$(REAL)/phone-lhaippp/frames.csv \
	  'lens={model: pinhole, fx: 573.85, fy: 575.04, cx: 406.01, cy: 309.01}' orientation=yxz out=data/real/clips/phone category=pan
	$(BIN)/fwstab benchmark 'clips=[data/real/clips/karma,data/real/clips/phone]' \
	  report_dir=reports/benchmark-real work_dir=outputs/benchmark-real figures.category=open_space \
	  'figures.frames=[30,60,90]' 'regenerate=make report-real'

## The footage benchmark (reports/benchmark-footage/): the shared GoPro Karma clip re-rendered with injected jitter
## (2 test clips, seed 200), every method and the offline + online models.
report-footage: venv
	test -d data/synth-footage || $(BIN)/fwstab synthesize out=data/synth-footage name=synth-footage seed=200 \
	  synth/scene=footage synth.scene.path=$(REAL)/gopro-karma/karma.mp4 synth/video=medium synth.video.duration_s=4.0 \
	  'splits={train: 0, val: 0, test: 2}' 'categories=[open_space, pan]'
	$(BIN)/fwstab benchmark data=data/synth-footage \
	  'methods=[none,plain3d,lowpass,gyroflow_default,causal,flow_only,optimal,vidstab]' 'models=[full,online]' \
	  report_dir=reports/benchmark-footage work_dir=outputs/benchmark-footage 'figures.frames=[30,60,90]' \
	  'regenerate=make report-footage'

## The robustness report (reports/robustness/): every fault family (conf/synth/faults/) on the benchmark's test
## clips against the methods, scored on the ground truth without rendering; each family's split is synthesized once
## under data/ (the footage recipe's families too: the shared GoPro Karma clip); ~2 h on 2 shared cores.
## The live mode's report (reports/live/): latency of 720p60 / 1080p60 realtime replays and the live paths'
## quality against offline at path level (fwstab benchmark live), the classical paths' and the online model's
## (method=model with the shipped online weights, beside offline method=model).
report-live: venv
	test -d data/synth-faults-none || $(BIN)/fwstab synthesize plan=benchmark synth/faults=none \
	  out=data/synth-faults-none name=synth-faults-none
	$(BIN)/fwstab benchmark live quality=true quality_data=data/synth-faults-none report_dir=reports/live \
	  'regenerate=make report-live'

report-robustness: venv
	$(BIN)/fwstab benchmark robustness 'sets=[synth,footage]' footage_video=$(REAL)/gopro-karma/karma.mp4 \
	  'regenerate=make report-robustness'

## Run the walkthrough notebook top to bottom (as its slow test does); the executed copy is
## notebooks/walkthrough.executed.ipynb (not committed), its files are under outputs/notebook/.
notebook: venv
	cd notebooks && OMP_NUM_THREADS=1 ../$(BIN)/python -c "import nbclient, nbformat; \
	nb = nbformat.read('walkthrough.ipynb', as_version=4); nbclient.NotebookClient(nb, timeout=900).execute(); \
	nbformat.write(nb, 'walkthrough.executed.ipynb'); print('wrote notebooks/walkthrough.executed.ipynb')"

test-all: venv
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n 2 -m "slow or not slow"

## ruff, and the layer order of the packages (import-linter: pyproject.toml [tool.importlinter]).
lint: venv
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	$(BIN)/lint-imports

clean:
	rm -rf $(VENV) outputs multirun .pytest_cache
