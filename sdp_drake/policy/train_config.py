"""Training configs: one run as a file, ``configs/train/NAME.yaml``::

    description: what this run is for
    data:
      recipe: configs/data/sdp.yaml   # the files this data recipe (or a list of them) collects ...
      dir: data/sdp                   # ... into this folder (default: data/<recipe name>)
      aux_blocks: true                # regress every block's (x, y) from the image tokens
      instructed_target: true         # ... and the named blocks', which condition the denoiser
    variant: sdp
    preset: default
    steps: 15000
    seed: 14
    policy:                           # PolicyConfig fields that differ from the preset, by section
      model: {keypoints: 8}
      data: {aug_proprio: 0.05}

A config may start from another (``base: sdp.yaml``, relative to its folder) and name only
what differs, as the ablation configs do. It is run by ``sdp-drake train --config configs/train/NAME.yaml [KEY=VALUE ...] --out runs/NAME``.
``KEY=VALUE`` overrides any entry (``steps=200``, ``policy.optim.lr=1e-4``, ``variant=lcdp``).
``sdp-drake train --data FILE... [--variant V] [KEY=VALUE ...]`` builds the same config from
the files (:meth:`TrainJob.from_data`), so both forms take the same entries.
A policy field named without its section (the layout before the config split) is an error
naming where it moved. The block columns that ``aux_blocks``, ``instructed_target`` and ``target_yaw`` need are read from
the data files' own ``block_columns`` metadata (written at collection), so that training never
builds a Drake plant. The run folder keeps ``config.yaml``: the resolved config, the overrides
and the data files.
"""

from __future__ import annotations

import dataclasses
import glob
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py

from sdp_drake.data_recipe import load_recipe
from sdp_drake.demos import data_attrs, parts_dir
from sdp_drake.typed_config import ConfigError, apply_overrides, from_mapping, load_layered_yaml

from .config import FIELD_SECTIONS, PRESETS, VARIANTS, flat_overrides

RUN_CONFIG_FILE = "config.yaml"
BLOCK_FIELDS = ("aux_state_columns", "target_blocks", "target_yaw_columns")  # what data.aux_blocks sets


@dataclass(frozen=True)
class DataSection:
    """Which demonstrations to train on, and which of their recorded columns to regress."""

    recipe: str | list[str] | None = None  # data recipes: their files, each under data/<recipe name>
    dir: str | None = None  # with one recipe: its output folder instead of data/<recipe name>
    files: list[str] = field(default_factory=list)  # HDF5 files or globs, besides the recipe's
    aux_blocks: bool = False  # regress every block's (x, y) from the image tokens
    instructed_target: bool = False  # also the named blocks' (x, y), conditioning the denoiser
    target_yaw: bool = False  # each named block's target also carries its yaw (cos 4 yaw, sin 4 yaw)


@dataclass(frozen=True)
class TrainConfig:
    """A training run: data, variant, preset, budget, seed and the non-default policy fields."""

    data: DataSection
    variant: str = "sdp"
    preset: str = "default"
    steps: int | None = None  # optimiser steps (default: the preset's)
    seed: int = 0
    init: str | None = None  # start from an earlier run's weights (its folder or train_state.pt, a policy
    #                          .safetensors or a shipped name such as sdp_default), fresh optimiser and schedule
    threads: int | None = None  # torch threads (default: torch's; 1 per run when runs share the cores)
    fp16_export: bool = True  # policy.safetensors in float16 (half the size, same closed loop)
    tensorboard: bool = False  # also log to OUT/tensorboard (the tensorboard extra); like --tensorboard
    image_cache: bool = True  # memory-map the resized frames from FILE.hdf5.cache/ (false: hold them in memory)
    description: str = ""
    policy: dict[str, Any] = field(default_factory=dict)  # {section: {field: value}} of PolicyConfig, checked

    def data_files(self) -> list[Path]:
        """The data files, recipe's first; ConfigError naming the first missing one."""

        files: list[Path] = []
        for name in self.recipes:
            recipe = load_recipe(name)
            folder = Path(self.data.dir) if self.data.dir else Path("data") / recipe.name
            for path in recipe.files(folder):
                if not path.is_file():
                    raise ConfigError(f"data file {path} is missing: run sdp-drake collect --recipe {name} --out {folder}")
                files.append(path)
        for pattern in self.data.files:
            # a file that exists is itself, whatever its name holds ([, *); anything else a glob
            matches = [Path(pattern)] if Path(pattern).is_file() else sorted(Path(p) for p in glob.glob(pattern))
            if not matches:
                raise ConfigError(f"data file {pattern} does not exist")
            files += matches
        if not files:
            raise ConfigError("data names no files: give data.recipe or data.files")
        for path in files:
            if not h5py.is_hdf5(path):
                raise ConfigError(f"data file {path} is not an HDF5 file")
            if parts_dir(path).exists():  # its collection is going on, or stopped part-way
                raise ConfigError(f"data file {path} is not finished ({parts_dir(path).name} beside it): "
                                  "let its collection end, or run it again to go on with it")
        return files

    @property
    def recipes(self) -> list[str]:
        """The data recipes named, in order."""
        recipe = self.data.recipe
        return [] if recipe is None else [recipe] if isinstance(recipe, str) else list(recipe)

    def policy_overrides(self, files: list[Path], blocks: list[dict[str, Any]] | None = None) -> dict[str, Any]:
        """PolicyConfig fields: ``policy`` plus the block columns the data section asks for, from
        the ``files``' metadata, or from ``blocks`` in its layout (a station's: no data needed)."""
        values = {name: value for fields in self.policy.values() for name, value in fields.items()}
        if self.data.aux_blocks:
            values |= block_overrides(block_columns(files) if blocks is None else blocks,
                                      self.data.instructed_target, self.data.target_yaw)
        return values


def block_overrides(blocks: list[dict[str, Any]], instructed_target: bool, target_yaw: bool) -> dict[str, Any]:
    """The PolicyConfig fields of ``aux_blocks`` (and ``instructed_target``, ``target_yaw``)
    for the block columns ``blocks`` (:func:`block_columns`' layout)."""
    values: dict[str, Any] = {"aux_state_columns": tuple(c for b in blocks for c in b["xy"])}
    if instructed_target:
        values["target_blocks"] = tuple(b["colour"] for b in blocks)
    if target_yaw:
        values["target_yaw_columns"] = tuple(c for b in blocks for c in b["quaternion"])
    return values


def block_columns(files: list[Path]) -> list[dict[str, Any]]:
    """The ``block_columns`` metadata all ``files`` share; ConfigError if one lacks or differs."""
    layout = None
    for path in files:
        here = data_attrs(path).get("block_columns")
        if here is None:
            raise ConfigError(f"{path} records no block_columns (collected before they were written): "
                              "collect it again to train with aux_blocks")
        if layout is None:
            layout, first = here, path
        elif here != layout:
            raise ConfigError(f"{path} places the blocks in other state columns than {first}: "
                              "one run cannot regress both")
    assert layout is not None
    return layout


def _check(cfg: TrainConfig, where: str, columns: bool = False) -> TrainConfig:
    if cfg.variant not in VARIANTS:
        raise ConfigError(f"{where}: variant: unknown variant {cfg.variant!r}; one of {', '.join(VARIANTS)}")
    if cfg.preset not in PRESETS:
        raise ConfigError(f"{where}: preset: unknown preset {cfg.preset!r}; one of {', '.join(PRESETS)}")
    if cfg.steps is not None and cfg.steps < 0:
        raise ConfigError(f"{where}: steps must be >= 0, got {cfg.steps}")
    if cfg.seed < 0:
        raise ConfigError(f"{where}: seed must be >= 0, got {cfg.seed}")
    if cfg.threads is not None and cfg.threads < 1:
        raise ConfigError(f"{where}: threads must be >= 1, got {cfg.threads}")
    if cfg.data.dir is not None and len(cfg.recipes) != 1:
        raise ConfigError(f"{where}: data.dir is the folder of one recipe; with {len(cfg.recipes)} each goes to "
                          "data/<recipe name>")
    if cfg.data.instructed_target and not cfg.data.aux_blocks:
        raise ConfigError(f"{where}: data.instructed_target reads the positions that data.aux_blocks loads: set both")
    if cfg.data.target_yaw and not cfg.data.instructed_target:
        raise ConfigError(f"{where}: data.target_yaw adds the yaw to the instructed target: set instructed_target too")
    checked = flat_overrides(cfg.policy, where, "policy.")
    # the block columns come from the data files' metadata (data.aux_blocks); only the --data
    # form (``columns``: data without that metadata) may give them as policy fields instead
    own = ("steps",) if columns and not cfg.data.aux_blocks else ("steps", *BLOCK_FIELDS)
    for key in own:
        if key in checked:
            raise ConfigError(f"{where}: policy.{FIELD_SECTIONS[key]}.{key} is set by the config's own "
                              f"{'steps' if key == 'steps' else 'data section'} entry")
    by_section: dict[str, dict[str, Any]] = {}
    for key, value in checked.items():
        by_section.setdefault(FIELD_SECTIONS[key], {})[key] = value
    return dataclasses.replace(cfg, policy=by_section)


def parse_train_config(raw: dict[str, Any], where: str, columns: bool = False) -> TrainConfig:
    """A TrainConfig from a mapping (a file's, overrides applied); ConfigError on any problem.
    ``columns``: the block column fields may be given as policy fields (the --data form)."""
    return _check(from_mapping(TrainConfig, raw, where), where, columns)


def _with_overrides(base: dict[str, Any], overrides: list[str], where: str,
                    columns: bool = False) -> tuple[TrainConfig, dict[str, Any]]:
    """``base`` with the ``KEY=VALUE`` overrides, parsed; an error an override causes names it."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"{where}: override {item!r} expects KEY=VALUE")
    raw = apply_overrides(base, overrides)
    try:
        return parse_train_config(raw, where, columns), raw
    except ConfigError as exc:
        try:
            parse_train_config(base, where, columns)
        except ConfigError:
            raise exc from None  # the file's own error (or one an override did not cure)
        for i, item in enumerate(overrides):  # the first override after which the mapping fails
            try:
                parse_train_config(apply_overrides(base, overrides[: i + 1]), where, columns)
            except ConfigError:
                raise ConfigError(f"{exc} (override {item})") from None
        raise


def load_train_config(path: str | Path, overrides: list[str] | None = None) -> tuple[TrainConfig, dict[str, Any]]:
    """The config of file ``path`` with ``KEY=VALUE`` overrides, and the resolved mapping to store."""
    return _with_overrides(load_layered_yaml(path), list(overrides or []), str(path))


DATA_FORM_WHERE = "command line"


def data_train_config(files: list[str | Path], variant: str | None = None,
                      overrides: list[str] | None = None) -> tuple[TrainConfig, dict[str, Any]]:
    """The config ``sdp-drake train --data FILE... [--variant V] [KEY=VALUE ...]`` runs: those
    files (``data.files``), the variant (default sdp), float32 export (what the flag form has
    always written) and the overrides; the mapping holds only what was given besides. The block
    columns may also be given as policy fields (``policy.model.aux_state_columns=[0, 1]``), for data
    that records no ``block_columns``."""
    overrides = list(overrides or [])
    for item in overrides:
        key = item.partition("=")[0].strip()
        if key == "variant" or key in ("data.files", "data.recipe", "data.dir"):
            raise ConfigError(f"{DATA_FORM_WHERE}: override {item}: with --data, use --{key.partition('.')[0]}")
    base: dict[str, Any] = {"data": {"files": [str(f) for f in files]}, "fp16_export": False}
    if variant is not None:
        base["variant"] = variant
    return _with_overrides(base, overrides, DATA_FORM_WHERE, columns=True)


@dataclass(frozen=True)
class TrainJob:
    """One run of ``sdp-drake train``: its training config, the mapping that was parsed into it (a
    key absent there was not given, and a resumed run checks only what was given) and, for a config
    file's run, the file and overrides that ``OUT/config.yaml`` records and a resume compares."""

    config: TrainConfig
    raw: dict[str, Any]
    config_file: Path | None = None  # None: the --data form, which keeps no config.yaml
    overrides: tuple[str, ...] = ()

    @classmethod
    def from_file(cls, path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> TrainJob:
        """``--config FILE [KEY=VALUE ...]``."""
        cfg, raw = load_train_config(path, list(overrides))
        return cls(cfg, raw, Path(path), tuple(overrides))

    @classmethod
    def from_data(cls, files: list[str | Path], variant: str | None = None,
                  overrides: list[str] | tuple[str, ...] = ()) -> TrainJob:
        """``--data FILE... [--variant V] [KEY=VALUE ...]``."""
        cfg, raw = data_train_config(files, variant, list(overrides))
        return cls(cfg, raw, None, tuple(overrides))

    def record(self, files: list[Path]) -> dict[str, Any] | None:
        """What the run folder keeps as ``config.yaml`` (None for the --data form)."""
        return None if self.config_file is None else run_record(self.config_file, self.raw, list(self.overrides), files)


def run_record(path: str | Path, raw: dict[str, Any], overrides: list[str], files: list[Path]) -> dict[str, Any]:
    """What a run folder keeps of its config: the file, the overrides, the resolved mapping, the data."""
    return {"config_file": Path(path).as_posix(), "overrides": list(overrides), "resolved": raw,
            "data_files": [p.as_posix() for p in files]}
