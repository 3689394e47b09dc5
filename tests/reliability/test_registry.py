"""The registry of fusion models: a sixth method, defined here, runs through every path
that fuses (``reliability fit``, ``fuse --params``, the online replay, the gate and the
main job) without a line of the library changed."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxintent as ji
from jaxintent import cli, online, reliability
from jaxintent.apps import reproduce
from jaxintent.config import load_config
from jaxintent.data.outputs import ClassifierOutputs, OutputNames, save_outputs
from jaxintent.robot.gate import fused_per_ask
from tests.helpers import assert_close

MODALITIES = ("speech", "gesture", "gaze")
INTENTIONS = ("board", "tomato", "potato")
GRID = (0.25, 0.5, 1.0, 2.0)


def _fuse(params, log_probs, mask=None, quality=None):
    del quality
    return ji.fuse(log_probs, mask, jnp.broadcast_to(params, log_probs.shape[-2:-1]))


def _fit(outputs, *, config, key):
    """The weight of ``GRID`` of least calibration NLL (a tempered IOP)."""
    del config, key
    lp, mask = jnp.asarray(outputs.log_probs), jnp.asarray(outputs.mask)
    nll = [float(ji.metrics.nll(_fuse(jnp.float32(w), lp, mask), jnp.asarray(outputs.labels)))
           for w in GRID]
    chosen = GRID[int(np.argmin(nll))]
    return jnp.float32(chosen), {"grid": list(GRID), "nll": nll, "chosen": chosen}


def _from_dict(record, names):
    del names
    weight = float(record["shared_weight"])
    if not weight >= 0:
        raise ValueError("\"shared_weight\" must be ≥ 0")
    return jnp.float32(weight)


SHARED = reliability.FusionModel(
    name="shared", description="log pool, one weight shared by every modality",
    init=lambda m, k, q=0: jnp.float32(1.0), fit=_fit, fuse=_fuse,
    to_dict=lambda params, names: {"shared_weight": float(params)}, from_dict=_from_dict,
    repeat=lambda params, times: params)


@pytest.fixture
def shared():
    with reliability.registry.registered(SHARED):
        yield SHARED


def _outputs(rng, n):
    """Over-confident classifiers: right 60 % of the time, saying so with 95 %."""
    labels = rng.integers(len(INTENTIONS), size=n)
    said = np.where(rng.random((n, len(MODALITIES))) < 0.6, labels[:, None],
                    rng.integers(len(INTENTIONS), size=(n, len(MODALITIES))))
    p = np.full((n, len(MODALITIES), len(INTENTIONS)), 0.025)
    np.put_along_axis(p, said[..., None], 0.95, axis=-1)
    return ClassifierOutputs(np.log(p).astype(np.float32), np.ones(p.shape[:2], bool), labels,
                             MODALITIES, INTENTIONS)


def test_registering_needs_a_fusion_model_with_a_new_identifier(shared):
    registry = reliability.registry
    assert registry.names()[-1] == "shared" and "shared" in registry.learned()
    with pytest.raises(ValueError, match="already registered"):
        reliability.registry.register(SHARED)
    with pytest.raises(ValueError, match="Python identifier"):
        reliability.registry.register(SHARED._replace(name="my pool"))
    with pytest.raises(TypeError, match="FusionModel"):
        reliability.registry.register(object())
    with pytest.raises(ValueError, match="built-in"):
        reliability.registry.unregister("iop")


def test_a_sixth_method_runs_through_fit_fuse_replay_and_the_gate(shared, tmp_path, capsys):
    calibration = _outputs(np.random.default_rng(0), 300)
    source = save_outputs(calibration, tmp_path / "calibration.npz")
    params = tmp_path / "shared.json"
    assert cli.main(["reliability", "fit", str(source), "--method", "shared",
                     "--out", str(params)]) == 0
    assert "fitted the shared model" in capsys.readouterr().out
    record = json.loads(params.read_text())
    expected, _ = _fit(calibration, config=None, key=None)
    assert record["method"] == "shared" and record["shared_weight"] == float(expected)
    assert float(expected) < 1.0  # over-confident classifiers: tempered below the IOP

    # fuse --params: the table's rows fused with the file's weight, a missing row masked.
    rows = {"speech": [0.2, 0.5, 0.3], "gaze": [0.6, 0.3, 0.1]}
    table = tmp_path / "t.json"
    table.write_text(json.dumps({m: dict(zip(INTENTIONS, r, strict=True))
                                 for m, r in rows.items()}))
    assert cli.main(["fuse", str(table), "--params", str(params), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["fusion"]["method"] == "shared" and result["fusion"]["left_out"] == ["gesture"]
    weight = float(expected)
    want = jax.nn.softmax(weight * np.log(np.array(list(rows.values()))).sum(0))
    assert_close([result["fused"][i] for i in INTENTIONS], want, atol=1e-5)

    # The online replay and the gate take the loaded fusion like any other.
    loaded = reliability.load(params, OutputNames(MODALITIES, INTENTIONS))
    assert loaded.model is SHARED and float(loaded.params) == weight
    test = _outputs(np.random.default_rng(1), 5)
    times = np.tile(np.arange(3, dtype=np.float32), (5, 1))
    grid_lp = np.repeat(test.log_probs[:, None], 3, axis=1)
    grid_ok = np.broadcast_to(np.arange(3)[None, :, None] >= np.arange(3)[None, None, :],
                              (5, 3, 3)).copy()  # modality m speaks from cut m on
    replayed = online.replay_grid(times, grid_lp, grid_ok, fusion=loaded)
    assert_close(replayed[:, -1], loaded.fuse(jnp.asarray(test.log_probs)), atol=1e-5)
    assert_close(replayed[:, 0], loaded.fuse(jnp.asarray(test.log_probs),
                                             jnp.asarray(grid_ok[:, 0])), atol=1e-5)
    asks = jnp.asarray(test.log_probs[:2])  # two observations of one episode
    pooled = fused_per_ask(asks, jnp.ones((2, 3), bool), True, loaded)
    assert_close(pooled[1], _fuse(loaded.params, asks.reshape(6, 3)), atol=1e-5)


@pytest.mark.slow
def test_a_sixth_method_runs_through_the_main_job(shared, tmp_path):
    # Only fusion on clean outputs matters here: one epoch, no degraded conditions.
    config = load_config("smoke", ["speech.epochs=1", "reliability_conditions={}",
                                   "reliability_mixed={}"])
    config.reliability.methods = ("weighted", "shared")
    results = reproduce.run(config, tmp_path, progress=False)
    for condition, methods in results.fusion_methods.items():
        assert list(methods) == ["iop", "weighted", "shared"], condition
        assert methods["shared"]["selection"]["chosen"] in GRID
        assert methods["shared"]["params"] == {
            "shared_weight": methods["shared"]["selection"]["chosen"]}
    assert "shared" in results.fusion_comparisons["clean"]
    report = (tmp_path / "report.md").read_text()
    assert "shared: log pool, one weight shared by every modality" in report
    assert (tmp_path / "fusion_methods.png").stat().st_size > 10_000
