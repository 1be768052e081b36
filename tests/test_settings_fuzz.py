"""A hundred random values per bounded setting of afst-train and afst-eval (issue 24): each is
refused with a ValueError that names the key, or accepted, kept as given and in range; never
another exception (which the command line would show as a traceback or a puzzle)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf
from tiny_runs import config_with

from afst_rl.evaluation.cli import INTEGER_KEYS, check_eval_settings
from afst_rl.training.cli import CONF_DIR
from afst_rl.training.train import setting_bounds

# what a command line can hand a setting once Hydra has parsed it
VALUES = st.one_of(
    st.integers(-(10**9), 10**9),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.none(),
    st.text(max_size=4),
    st.lists(st.integers(-3, 70), max_size=4),
)
# derandomize: the same 100 values each run (a reproducible CI), no example database on disk
FUZZ = settings(
    max_examples=100,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def _stored(cfg, name: str):
    owner, _, attr = name.rpartition(".")
    value = getattr(getattr(cfg, owner) if owner else cfg, attr)
    return list(value) if isinstance(value, tuple) else value


BOUNDS = setting_bounds()  # every setting's declared bound, by dotted name


@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_train_setting_is_refused_by_name_or_accepted_in_range(name):
    ok = BOUNDS[name].ok

    @FUZZ
    @given(VALUES)
    def check(value):
        try:
            cfg = config_with(name, value)
        except ValueError as err:
            assert name.rsplit(".", 1)[-1] in str(err), (name, value, str(err))
            return
        assert ok(_stored(cfg, name)), (name, value)
        assert _stored(cfg, name) == value or (value is None and _stored(cfg, name) is None)

    check()


EVAL_KEYS = [*INTEGER_KEYS, "max_sim_time", "threads", "resolution", "label"]


@pytest.mark.parametrize("name", EVAL_KEYS)
def test_eval_setting_is_refused_by_name_or_accepted_in_range(name):
    base = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "eval.yaml"))
    base.pop("hydra")

    @FUZZ
    @given(VALUES)
    def check(value):
        cfg = OmegaConf.create({**base, name: value})
        try:
            check_eval_settings(cfg)
        except ValueError as err:
            assert name in str(err), (name, value, str(err))
            return
        if name in INTEGER_KEYS or name == "threads":
            low = INTEGER_KEYS.get(name, 0)
            assert (value is None and name in ("max_decisions", "threads")) or (
                isinstance(value, int) and not isinstance(value, bool) and value >= low
            ), (name, value)
        elif name == "label":  # null: the method's name
            assert value is None or (isinstance(value, str) and value.strip()), value
            assert value is None or (value.isprintable() and "|" not in value), value
        elif value is not None or name != "max_sim_time":
            assert isinstance(value, int | float) and not isinstance(value, bool)
            assert math.isfinite(value) and value > 0, (name, value)

    check()
