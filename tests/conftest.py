"""Shared fixtures: the reference stage as raw SI config, and cached model builds."""
from __future__ import annotations

import copy
import json
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from fmu_gearbox.config import load_raw, normalize_units, parse_config
from fmu_gearbox.analysis.damping import build_model

ROOT = Path(__file__).resolve().parent.parent
REF_CONFIG = ROOT / "configs" / "wt_2p2MW_stage1.toml"


def ref_raw() -> dict:
    """The reference stage config, SI-normalised (a fresh copy)."""
    return normalize_units(load_raw(REF_CONFIG))


@lru_cache(maxsize=32)
def _build(key: str):
    return build_model(parse_config(json.loads(key)))


def model_from(raw: dict):
    """Build (and cache) a model from a raw SI config."""
    return _build(json.dumps(raw, sort_keys=True))


def modified(**changes) -> dict:
    """Reference raw config with dotted-path changes, e.g. {'mesh.model': 'constant'}."""
    raw = ref_raw()
    for path, val in changes.items():
        d = raw
        keys = path.split(".")
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        d[keys[-1]] = val
    return raw


@pytest.fixture(scope="session")
def ref_model():
    return model_from(ref_raw())


@pytest.fixture(scope="session")
def ref_fmu(tmp_path_factory):
    """The reference stage's FMU, built (or reused by its content stamp) in a session folder."""
    from fmu_gearbox.studies import harness

    return harness.ensure_fmu(harness.DEFAULT_CONFIG,
                              out=tmp_path_factory.mktemp("fmu") / "PlanetaryGearbox.fmu",
                              quiet=True)
