"""Sweeps: in-process, joblib pool and a local two-worker Dask cluster give the same table."""

import math

import pytest

from filtered_ik.controllers.pinv import PseudoInverseController
from filtered_ik.errors import InvalidParameterError
from filtered_ik.experiments.benchmark import sweep
from filtered_ik.experiments.benchmark.metrics import TIMING_COLUMNS
from filtered_ik.experiments.benchmark.sweep import RunSpec, default_specs, run_sweep

SHORT = (("period", 1.0), ("cycles", 0.25))


#: The deployed peers, where installed: each on the ideal and the physics plant.
PEERS = tuple(m for m in ("servo-scaling", "mink", "drake") if m in sweep.available_methods())


def _specs():
    return [
        RunSpec(m, "ur5:wrist-pass", v, params=p, scenario_params=SHORT)
        for m, p in (("filtered", (("gamma", 1.5e4),)), ("sdls", ()))
        for v in ("clean", "noise", "delay", "physics", "physics-noise")
    ] + [RunSpec(m, "ur5:wrist-pass", v, scenario_params=SHORT) for m in PEERS for v in ("clean", "physics")]


def _rows(results):
    return [{k: v for k, v in r.row.items() if k not in TIMING_COLUMNS} for r in results]


def _same(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert ra.keys() == rb.keys()
        for k in ra:
            x, y = ra[k], rb[k]
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), k


@pytest.mark.slow
def test_process_pool_and_dask_cluster_match_exactly():
    distributed = pytest.importorskip("distributed")
    specs = _specs()
    lines = []
    serial = _rows(run_sweep(specs, jobs=1, progress=lines.append))
    assert len(lines) == len(specs) and lines[-1].startswith(f"[{len(specs)}/{len(specs)}]")
    pool = _rows(run_sweep(specs, jobs=2, progress=lambda _: None))
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        dask = _rows(run_sweep(specs, scheduler=cluster.scheduler_address, progress=lambda _: None))
    _same(serial, pool)
    _same(pool, dask)
    assert {r["variant"] for r in pool} == {"clean", "noise", "delay", "physics", "physics-noise"}
    assert {r["method"] for r in pool} == {"filtered", "sdls", *PEERS}


def test_noise_is_common_to_all_methods():
    a, b = RunSpec("dls", "ur5:wrist-pass", "noise"), RunSpec("pinv", "ur5:wrist-pass", "noise")
    assert a.seed == b.seed and a.seed != RunSpec("dls", "ur5:wrist-pass", "noise", dt=2e-3).seed


@pytest.mark.slow
def test_default_specs_and_bad_choices(monkeypatch):
    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT", "1s")
    specs = default_specs(["filtered", "dls"], ["zebra_zero:paper-2"])
    suite = [s for s in specs if s.group == "suite"]
    # the ideal plant clean/noise/delay and the physics plant clean/noise/latency (MuJoCo installed)
    assert [s.variant for s in suite[::2]] == list(sweep.DEFAULT_VARIANTS)
    assert len(suite) == 2 * 6 and all(s.record == (s.variant in ("clean", "physics")) for s in suite)
    assert sweep.VARIANTS["physics-noise"] == sweep.VARIANTS["noise"]
    assert sweep.VARIANTS["physics-delay"] == sweep.VARIANTS["delay"]
    assert len([s for s in specs if s.group == "map"]) == 4 * 5  # per dt: one DLS + four Γ
    for bad in ({"methods": ["nope"]}, {"scenario_ids": ["ur5:nope"]}, {"variants": ["loud"]}):
        with pytest.raises(InvalidParameterError):
            default_specs(**bad)
    with pytest.raises(InvalidParameterError):
        run_sweep([], jobs=0)
    with pytest.raises(InvalidParameterError):
        run_sweep(_specs()[:1], scheduler="tcp://127.0.0.1:1", progress=lambda _: None)


class _MyPinv(PseudoInverseController):
    """A user's own baseline: the pseudoinverse again, under another name."""


def test_a_users_own_controller_runs_under_its_name():
    spec = RunSpec("pinv", "ur5:wrist-pass", scenario_params=SHORT)
    mine = RunSpec("my-pinv", "ur5:wrist-pass", scenario_params=SHORT, controller=_MyPinv)
    a, b = run_sweep([spec, mine], progress=lambda _: None)
    assert b.row["method"] == "my-pinv" and b.row["rms_error_m"] == a.row["rms_error_m"]


@pytest.mark.slow
def test_reusing_saved_rows_gives_the_rows_a_rerun_gives(tmp_path):
    pd = pytest.importorskip("pandas")
    from filtered_ik.experiments.benchmark.suite import run_benchmark

    kw = {"methods": ["pinv", "dls"], "scenario_ids": ["ur5:wrist-pass"], "variants": ["clean", "noise"]}
    kw |= {"with_map": False, "progress": lambda _: None}
    run_benchmark(tmp_path / "a", **kw)
    run_benchmark(tmp_path / "b", reuse=tmp_path / "a", rerun=["dls"], **kw)
    a, b = (pd.read_parquet(tmp_path / x / "table.parquet") for x in "ab")
    keep = [c for c in a.columns if c not in TIMING_COLUMNS]
    pd.testing.assert_frame_equal(a[keep], b[keep])
    assert "2 rows reused from a/" in (tmp_path / "b" / "table.md").read_text(encoding="utf-8")
    with pytest.raises(InvalidParameterError, match="no complete benchmark results"):
        run_benchmark(tmp_path / "c", reuse=tmp_path / "nowhere", **kw)


_USER_MODULE = """
import numpy as np
from filtered_ik.controllers.base import Controller
from filtered_ik.limits import Limit


class Picky(Controller):
    name = "picky"

    def __init__(self, robot, dt=1e-3, *, mu=1e-4, **kwargs):
        super().__init__(robot, dt, **kwargs)
        if mu <= 0:
            raise ValueError(f"mu must be > 0, got {mu}")
        self.mu = float(mu)

    def _inverse_and_command(self, K, v):
        X = K.T @ np.linalg.inv(K @ K.T + self.mu * np.eye(K.shape[0]))
        return X @ v, X, 1.0


class SlowJoints(Limit):
    name = "slow-joints"

    def __init__(self, robot, s=0.05):
        self.n, self.s = robot.dof, float(s)

    def bounds(self, q, u_prev, dt):
        return np.full(self.n, -self.s), np.full(self.n, self.s)
"""


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "sweep_user_ext.py").write_text(_USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib

    return importlib.import_module("sweep_user_ext")


@pytest.mark.slow
def test_a_users_limit_is_logged_as_limits_on_and_may_be_given_as_its_class(user_module):
    """A user limit that binds was logged as limits "off" (the column read the position and
    velocity switches only); a Limit subclass in RunSpec.limits was an AttributeError."""
    text_spec = RunSpec("dls", "zebra_zero:approach", limits=("sweep_user_ext.SlowJoints:s=0.05",))
    by_text = sweep.run_one(text_spec).row
    by_class = RunSpec("dls", "zebra_zero:approach", limits=(user_module.SlowJoints,))
    assert by_class.limits == ("sweep_user_ext.SlowJoints",)
    row = sweep.run_one(by_class).row
    assert by_text["limits"] == row["limits"] == "on" and row["peak_joint_speed"] <= 0.05 * (1 + 1e-9)
    assert sweep.run_one(RunSpec("dls", "zebra_zero:approach")).row["limits"] == "off"
    assert "limits=" in sweep._label(by_class)  # the progress line names them without options too


def test_runspec_refuses_unknown_options_limit_objects_and_a_users_own_refusal(user_module, panda):
    with pytest.raises(InvalidParameterError, match=r"dls has no option 'bogus'\. Valid: .*alpha0"):
        sweep.run_one(RunSpec("dls", "zebra_zero:approach", params=(("bogus", 1.0),)))
    with pytest.raises(InvalidParameterError, match="text specs KIND"):
        RunSpec("dls", "zebra_zero:approach", limits=(user_module.SlowJoints(panda),))
    with pytest.raises(InvalidParameterError, match="tuple of limit specs"):
        RunSpec("dls", "zebra_zero:approach", limits="position")
    with pytest.raises(InvalidParameterError, match=r"sweep_user_ext.Picky \(mu=-1\): mu must be > 0"):
        sweep.run_one(RunSpec("sweep_user_ext.Picky", "zebra_zero:approach", params=(("mu", -1.0),)))


def test_benchmark_cli_a_users_refused_gain_is_one_line_and_exit_2(user_module, tmp_path, capsys):
    from cli_helpers import cli, one_line_error

    argv = ["benchmark", "--out", str(tmp_path / "b"), "--methods", "sweep_user_ext.Picky:mu=-1"]
    assert cli([*argv, "--scenarios", "zebra_zero:approach", "--variants", "clean", "--no-map"]) == 2
    assert "mu must be > 0" in one_line_error(capsys)


def test_code_commit_is_a_hash_or_unknown_never_an_error(monkeypatch):
    """run.json's commit: git's short hash (+dirty) in a checkout; 'unknown' when git is missing."""
    import re

    assert re.fullmatch(r"[0-9a-f]{12}(\+dirty)?|unknown", sweep.code_commit())
    monkeypatch.setenv("PATH", "/nonexistent")
    assert sweep.code_commit() == "unknown"
