"""Streaming fusion against the batch pool: a replayed stream ends where ``fuse`` of its final
per-modality beliefs is, and every step in between is ``fuse`` of the beliefs so far."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxintent as ji
from jaxintent import online
from tests.helpers import assert_close, count_traces

M, K = 4, 9


def random_grid(rng, e, f, m=M, k=K, p_available=0.6):
    """Per-modality predictions at f cut times of e episodes, some cut times tied."""
    times = np.sort(rng.integers(0, f, (e, f)), axis=1).astype(np.float32) * 0.25
    lp = np.log(rng.dirichlet(np.full(k, 0.5), size=(e, f, m))).astype(np.float32)
    ok = rng.random((e, f, m)) < p_available
    return times, lp, ok


def reference_rows(events, m=M):
    """[T, M, K] rows and [T, M] mask after each event, by a plain loop: the latest
    available event of each modality replaces its row."""
    t_count, k = np.shape(events.log_probs)
    rows = np.full((m, k), ji.UNAVAILABLE, np.float32)
    mask = np.zeros(m, bool)
    all_rows, all_masks = [], []
    for t in range(t_count):
        if events.available[t]:
            rows[events.modality[t]] = events.log_probs[t]
            mask[events.modality[t]] = True
        all_rows.append(rows.copy())
        all_masks.append(mask.copy())
    return np.stack(all_rows), np.stack(all_masks)


def one(events, e):
    return online.Event(*(np.asarray(x)[e] for x in events))


def test_replay_is_fuse_of_the_beliefs_so_far_batched_and_not():
    rng = np.random.default_rng(0)
    events = online.events_from_grid(*random_grid(rng, e=5, f=6))
    batch = online.replay_batch(events, M)
    assert batch.log_probs.shape == (5, 6 * M, K) and batch.available.shape == (5, 6 * M, M)
    for e in range(5):
        stream = one(events, e)
        rows, mask = reference_rows(stream)
        single = online.replay(stream, M)
        expected = ji.fuse(jnp.asarray(rows), jnp.asarray(mask))
        assert_close(single.log_probs, expected, atol=1e-5)
        assert_close(batch.log_probs[e], expected, atol=1e-5)
        np.testing.assert_array_equal(single.available, mask)
        np.testing.assert_array_equal(single.times, stream.time)
        # The final posterior is fuse of the final rows and mask.
        assert_close(single.log_probs[-1], ji.fuse(jnp.asarray(rows[-1]),
                                                   jnp.asarray(mask[-1])), atol=1e-5)


def test_replay_grid_is_the_posterior_after_each_cut():
    rng = np.random.default_rng(7)
    times, lp, ok = random_grid(rng, e=4, f=5)            # tied cut times included
    grid = online.replay_grid(times, lp, ok)
    assert grid.shape == (4, 5, K)
    replay = online.replay_batch(online.events_from_grid(times, lp, ok), M)
    np.testing.assert_array_equal(grid, np.asarray(replay.log_probs)[:, M - 1::M])
    # After cut f: each modality's latest available prediction up to f, fused.
    for e in range(4):
        for f in range(5):
            seen = ok[e, :f + 1]
            last = np.where(seen.any(0), seen.shape[0] - 1 - np.argmax(seen[::-1], 0), 0)
            rows = lp[e, last, np.arange(M)]
            assert_close(grid[e, f], ji.fuse(jnp.asarray(rows), jnp.asarray(seen.any(0))),
                         atol=1e-5)
    with pytest.raises(ValueError, match=r"times: cut times must not fall along F; "
                                         r"episode 1: 0.75 at cut 2, then 0.25"):
        online.replay_grid(np.array([[0.0, 0.25, 0.5, 0.75], [0.0, 0.5, 0.75, 0.25]],
                                    np.float32), lp[:2, :4], ok[:2, :4])


def test_update_replays_like_replay():
    rng = np.random.default_rng(1)
    stream = one(online.events_from_grid(*random_grid(rng, e=1, f=5)), 0)
    state = online.init(M, K)
    fused = []
    for t in range(len(stream.time)):
        state = online.update(state, online.Event(*(x[t] for x in stream)))
        fused.append(online.posterior(state))
    assert_close(np.stack(fused), online.replay(stream, M).log_probs, atol=1e-6)
    assert int(state.updates) == int(stream.available.sum())
    assert float(state.time) == float(stream.time[-1])


def _some_state(rng):
    state = online.init(M, K)
    for m in (0, 2):
        lp = np.log(rng.dirichlet(np.ones(K))).astype(np.float32)
        state = online.update(state, online.Event.of(0.1 * (m + 1), m, lp))
    return state


@pytest.mark.parametrize("modality", [0, 1])  # one that has spoken, one that has not
def test_an_unavailable_event_changes_nothing_but_the_time(modality):
    rng = np.random.default_rng(2)
    state = _some_state(rng)
    lp = np.log(rng.dirichlet(np.ones(K))).astype(np.float32)
    after = online.update(state, online.Event.of(0.7, modality, lp, available=False))
    np.testing.assert_array_equal(online.posterior(after), online.posterior(state))
    np.testing.assert_array_equal(after.log_probs, state.log_probs)
    np.testing.assert_array_equal(after.available, state.available)
    assert int(after.updates) == int(state.updates)
    assert float(after.time) == np.float32(0.7)


def test_an_update_replaces_only_its_own_row():
    rng = np.random.default_rng(3)
    state = _some_state(rng)
    for m in range(M):
        lp = np.log(rng.dirichlet(np.ones(K))).astype(np.float32)
        after = online.update(state, online.Event.of(1.0, m, lp))
        others = np.arange(M) != m
        np.testing.assert_array_equal(after.log_probs[others], state.log_probs[others])
        np.testing.assert_array_equal(after.available[others], state.available[others])
        np.testing.assert_array_equal(after.log_probs[m], lp)  # replaced, not multiplied
        assert bool(after.available[m])
        assert int(after.updates) == int(state.updates) + 1


def test_step_is_update_then_posterior():
    rng = np.random.default_rng(4)
    state = _some_state(rng)
    fusion = ji.reliability.weighted(rng.uniform(0.2, 2.0, M))
    for m in range(M):
        event = online.Event.of(1.0, m, np.log(rng.dirichlet(np.ones(K))).astype(np.float32))
        new, fused = online.step(state, event, fusion)
        expected = online.update(state, event)
        for got, want in zip(new, expected, strict=True):
            np.testing.assert_array_equal(got, want)
        np.testing.assert_allclose(fused, online.posterior(expected, fusion), atol=1e-6)


def test_nothing_available_is_the_prior():
    state = online.init(M, K)
    assert state.log_probs.shape == (M, K) and not state.available.any()
    np.testing.assert_array_equal(state.log_probs, np.full((M, K), ji.UNAVAILABLE))
    assert_close(online.posterior(state), np.full(K, -np.log(K)))
    prior = np.random.default_rng(4).dirichlet(np.ones(K))
    with_prior = ji.reliability.Fusion(ji.reliability.registry.get("dirichlet"),
                                       ji.reliability.DirichletParams.from_alpha(
                                           np.broadcast_to(1 + np.eye(K), (M, K, K)), prior))
    assert_close(online.posterior(state, with_prior), np.log(prior), atol=1e-6)
    times, lp, ok = random_grid(np.random.default_rng(5), e=2, f=3)
    silent = online.replay_batch(online.events_from_grid(times, lp, ~np.ones_like(ok)), M)
    assert_close(silent.log_probs, np.full((2, 3 * M, K), -np.log(K)))


def test_order_within_equal_times_does_not_change_the_final_posterior():
    rng = np.random.default_rng(6)
    times, lp, ok = random_grid(rng, e=1, f=8)
    stream = one(online.events_from_grid(times, lp, ok), 0)
    final = online.replay(stream, M).log_probs[-1]
    for _ in range(5):
        # A random order of the events, kept sorted by time: only ties are permuted.
        order = np.lexsort((rng.random(len(stream.time)), stream.time))
        shuffled = online.Event(*(x[order] for x in stream))
        np.testing.assert_array_equal(online.replay(shuffled, M).log_probs[-1], final)


def test_every_fusion_model_matches_its_batch_fusion():
    rng = np.random.default_rng(7)
    events = online.events_from_grid(*random_grid(rng, e=3, f=4))
    finals = [reference_rows(one(events, e)) for e in range(3)]
    rows = jnp.asarray(np.stack([r[-1] for r, _ in finals]))
    mask = jnp.asarray(np.stack([m[-1] for _, m in finals]))
    w = rng.uniform(0, 2, M)
    got = online.replay_batch(events, M, fusion=ji.reliability.weighted(w)).log_probs[:, -1]
    assert_close(got, ji.fuse(rows, mask, jnp.asarray(w, jnp.float32)), atol=1e-5)
    alpha = rng.uniform(0.5, 3, (M, K, K)) + 2 * np.eye(K)
    dirichlet = ji.reliability.DirichletParams.from_alpha(alpha, rng.dirichlet(np.ones(K)))
    for fusion in (ji.reliability.weighted(rng.uniform(0.2, 2, (M, K)), 0.7),
                   ji.reliability.Fusion(ji.reliability.registry.get("dirichlet"), dirichlet),
                   ji.reliability.iop()):
        got = online.replay_batch(events, M, fusion=fusion).log_probs[:, -1]
        assert_close(got, fusion.fuse(rows, mask), atol=1e-5)
        state = online.State(rows[0], mask[0], jnp.float32(0), jnp.int32(0))
        assert_close(online.posterior(state, fusion), fusion.fuse(rows[0], mask[0]), atol=1e-5)


def test_update_vmaps_over_a_batch_of_states():
    rng = np.random.default_rng(8)
    b = 16
    states = jax.vmap(lambda _: online.init(M, K))(jnp.arange(b))
    lp = jnp.asarray(np.log(rng.dirichlet(np.ones(K), size=b)), jnp.float32)
    events = online.Event(jnp.ones(b), jnp.asarray(rng.integers(0, M, b), jnp.int32), lp,
                          jnp.asarray(rng.random(b) < 0.5))
    after = jax.vmap(online.update)(states, events)
    expected = jax.vmap(lambda s, e: online.posterior(online.update(s, e)))(states, events)
    assert_close(online.posterior(after), expected, atol=1e-6)  # a batched state fuses too


def test_replay_inside_an_outer_jit_checks_shapes_only():
    rng = np.random.default_rng(13)
    events = online.events_from_grid(*random_grid(rng, e=2, f=3))
    inside = jax.jit(lambda e: online.replay_batch(e, M).log_probs)
    assert_close(inside(events), online.replay_batch(events, M).log_probs, atol=1e-6)
    with pytest.raises(ValueError, match=r"events.time: expected shape \[E, T\]"):
        jax.jit(lambda e: online.replay_batch(e, M))(one(events, 0))


def test_events_from_grid_sorts_stably_by_time():
    times = np.array([0.5, 0.0, 0.5], np.float32)  # [F], shared; cut 1 comes first
    lp = np.log(np.random.default_rng(9).dirichlet(np.ones(K), size=(2, 3, 2)))
    ok = np.ones((2, 3, 2), bool)
    ok[1, 0, 1] = False
    events = online.events_from_grid(times, lp, ok)
    assert events.time.shape == (2, 6) and events.log_probs.shape == (2, 6, K)
    np.testing.assert_array_equal(events.time[0], [0.0, 0.0, 0.5, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(events.modality[0], [0, 1, 0, 1, 0, 1])
    assert_close(events.log_probs[0, 2], lp[0, 0, 0])   # cut 0 before cut 2 at one time
    assert_close(events.log_probs[0, 4], lp[0, 2, 0])
    assert not events.available[1, 3] and (events.log_probs[1, 3] == ji.UNAVAILABLE).all()
    assert events.time.dtype == np.float32 and events.modality.dtype == np.int32
    single = online.events_from_grid(times, lp[0], ok[0])
    for a, b in zip(single, events, strict=True):
        np.testing.assert_array_equal(a, b[0])


def test_jit_compiles_once_per_shape():
    # M = 3, K = 7 and T = 11 are shapes no other test compiles: the first call traces.
    rng = np.random.default_rng(10)

    def stream(t):
        lp = np.log(rng.dirichlet(np.ones(7), size=t)).astype(np.float32)
        return online.Event(np.sort(rng.random(t)).astype(np.float32),
                            rng.integers(0, 3, t).astype(np.int32), lp, rng.random(t) < 0.7)

    def run(s, weights):
        fusion = ji.reliability.weighted(weights)
        state = online.init(3, 7)
        e = online.Event.of(s.time[0], s.modality[0], s.log_probs[0], s.available[0])
        jax.block_until_ready(online.posterior(online.update(state, e), fusion))
        jax.block_until_ready(online.replay(s, 3, fusion=fusion))
        batch = online.Event(*(np.stack([x, x]) for x in s))
        jax.block_until_ready(online.replay_batch(batch, 3, fusion=fusion))

    with count_traces() as first:
        run(stream(11), np.ones(3, np.float32))
    assert len(first) >= 4, "no trace seen: has JAX renamed its trace event?"
    with count_traces() as again:
        for _ in range(3):  # new values, same shapes: nothing is traced again
            run(stream(11), rng.uniform(0, 2, 3).astype(np.float32))
        python_scalars = online.Event.of(0.25, 1, np.zeros(7, np.float32), True)
        online.update(online.init(3, 7), python_scalars)
    assert again == []
    with count_traces() as longer:
        run(stream(12), np.ones(3, np.float32))
    assert len(longer) >= 2  # the replays of a new T compile once more


@pytest.mark.parametrize(("change", "message"), [
    (lambda e: e._replace(time=e.time[::-1].copy()),
     r"events.time: not sorted: 0.5 s at 2 comes after 1 s at 1"),
    (lambda e: e._replace(time=np.where(np.arange(6) == 3, np.nan, e.time)),
     r"events.time: NaN at 3"),
    (lambda e: e._replace(modality=np.where(np.arange(6) == 2, 4, e.modality)),
     r"events.modality: 4 at 2 is outside \[0, 4\)"),
    (lambda e: e._replace(modality=e.modality - 1), r"events.modality: -1 at 0"),
    (lambda e: e._replace(log_probs=e.log_probs[:5]), r"events.log_probs: expected shape"),
    (lambda e: e._replace(log_probs=e.log_probs[..., 0]), r"events.log_probs: expected"),
    (lambda e: e._replace(available=e.available[:4]), r"events.available: expected shape"),
    (lambda e: e._replace(available=e.available.astype(int)), r"events.available: .*bool"),
    (lambda e: e._replace(modality=e.modality.astype(np.float32)), r"events.modality: .*int"),
    (lambda e: e._replace(log_probs=np.where(np.arange(6)[:, None] == 1, np.nan,
                                             e.log_probs)), r"events.log_probs: nan at \(1, 0\)"),
])
def test_bad_events_are_named_by_field_and_position(change, message):
    times = np.array([0.0, 0.5, 1.0], np.float32)
    lp = np.log(np.full((3, 2, K), 1 / K))
    events = online.events_from_grid(times, lp, np.ones((3, 2), bool))
    events = events._replace(modality=np.array([0, 1, 2, 3, 0, 1], np.int32))
    with pytest.raises(ValueError, match=message):
        online.replay(change(events), M)


def test_bad_batches_and_arguments_are_named():
    times, lp, ok = random_grid(np.random.default_rng(11), e=3, f=4)
    events = online.events_from_grid(times, lp, ok)
    time = np.array(events.time)
    time[1, 5] = -1.0
    with pytest.raises(ValueError, match=r"events.time: not sorted: -1 s at \(1, 5\)"):
        online.replay_batch(events._replace(time=time), M)
    with pytest.raises(ValueError, match=r"events.time: expected shape \[E, T\]"):
        online.replay_batch(one(events, 0), M)
    with pytest.raises(ValueError, match=r"events.time: expected shape \[T\]"):
        online.replay(events, M)
    with pytest.raises(ValueError, match=r"events.modality: 3 at \(0, 3\) is outside"):
        online.replay_batch(events, 3)
    with pytest.raises(ValueError, match=r"fusion: the 'weighted' model's parameters do not "
                       r"fit M = 4 modalities and K = 9 intentions"):
        online.replay_batch(events, M, fusion=ji.reliability.weighted(np.ones(3)))
    with pytest.raises(ValueError, match=r"weights: must be finite and ≥ 0; -1 at 2"):
        ji.reliability.weighted(np.array([1, 1, -1, 1.0]))
    dirichlet = ji.reliability.Fusion(ji.reliability.registry.get("dirichlet"),
                                      ji.reliability.DirichletParams.from_alpha(
                                          np.ones((M, K - 1, K - 1))))
    with pytest.raises(ValueError, match=r"'dirichlet' model's parameters do not fit"):
        online.replay_batch(events, M, fusion=dirichlet)
    with pytest.raises(TypeError, match=r"expected a jaxintent.reliability.Fusion"):
        online.replay_batch(events, M, fusion=np.ones(M))
    context = ji.reliability.registry.get("context")
    with pytest.raises(TypeError, match="quality signals"):
        online.replay_batch(events, M, fusion=ji.reliability.Fusion(context,
                                                                    context.init(M, K, 2)))


def test_bad_grids_are_named():
    times, lp, ok = random_grid(np.random.default_rng(12), e=2, f=3)
    with pytest.raises(ValueError, match=r"available: expected bool \[E, F, M\] = \(2, 3, 4\)"):
        online.events_from_grid(times, lp, ok[..., :3])
    with pytest.raises(ValueError, match=r"available: .*dtype int"):
        online.events_from_grid(times, lp, ok.astype(int))
    with pytest.raises(ValueError, match=r"times: expected real cut times \[E, F\] = \(2, 3\)"):
        online.events_from_grid(times[:, :2], lp, ok)
    with pytest.raises(ValueError, match=r"log_probs: expected floating-point \[E, F, M, K\]"):
        online.events_from_grid(times, lp[0, 0], ok[0, 0])
    bad = times.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"times: NaN at \(1, 2\)"):
        online.events_from_grid(bad, lp, ok)
    nan = lp.copy()
    nan[0, 1, 2, 5] = np.nan
    ok[0, 1, 2] = True
    with pytest.raises(ValueError, match=r"log_probs: nan at \(0, 1, 2, 5\) is available"):
        online.events_from_grid(times, nan, ok)
    ok[0, 1, 2] = False  # an unavailable prediction may hold anything: it is never read
    assert (online.events_from_grid(times, nan, ok).log_probs[0] == ji.UNAVAILABLE).any()


# --- the API fails loudly: indices in range, names resolved, values in checking mode --

LP3 = np.log(np.array([0.5, 0.3, 0.2], np.float32))
OUTSIDE = "update: event.modality 7 is outside [0, 4): the state has M = 4 modalities"


def test_an_index_outside_the_state_is_an_error_not_a_dropped_update():
    state = online.init(4, 3)
    with pytest.raises(ValueError, match=re.escape(OUTSIDE)):
        online.update(state, online.Event.of(0.0, 7, LP3))
    on_device = online.Event(jnp.float32(0), jnp.int32(7), jnp.asarray(LP3), jnp.bool_(True))
    with pytest.raises(ValueError, match=re.escape(OUTSIDE)):
        online.update(state, on_device)
    with pytest.raises(ValueError, match=re.escape("step: event.modality -1 is outside [0, 4)")):
        online.step(state, online.Event(np.float32(0), np.int32(-1), LP3, np.bool_(True)))
    # Traced, the index cannot be read first: it matches no row and is not counted ...
    after = jax.jit(lambda s, e: online.update(s, e))(state, on_device)
    assert not after.available.any() and int(after.updates) == 0 and float(after.time) == 0
    # ... unless the checking mode is on, which raises when the compiled code runs.
    with ji.checks():
        with pytest.raises(jax.errors.JaxRuntimeError, match=re.escape(OUTSIDE)):
            jax.block_until_ready(jax.jit(lambda s, e: online.update(s, e))(state, on_device))
        states = jax.vmap(lambda _: online.init(4, 3))(jnp.arange(2))
        events = online.Event(jnp.zeros(2), jnp.asarray([1, 9], jnp.int32),
                              jnp.tile(jnp.asarray(LP3), (2, 1)), jnp.ones(2, bool))
        with pytest.raises(ValueError, match=re.escape("update: event.modality 9 is outside")):
            jax.vmap(online.update)(states, events)


def test_modalities_can_be_named():
    event = online.Event.of(0.0, "objects", LP3, modalities=ji.MODALITIES)
    assert event.modality.dtype == np.int32 and int(event.modality) == 3
    state = online.update(online.init(4, 3), event)
    assert state.available.tolist() == [False, False, False, True]
    mine = online.Event.of(0.1, "gaze", LP3, modalities=("speech", "gaze"))
    assert int(mine.modality) == 1
    with pytest.raises(ValueError, match=re.escape(
            "Event.of: no modality 'object'; known: ['speech', 'gesture', 'gaze', 'objects']")):
        online.Event.of(0.0, "object", LP3, modalities=ji.MODALITIES)
    with pytest.raises(ValueError, match=re.escape(
            "Event.of: modality 'objects' is a name; pass modalities=")):
        online.Event.of(0.0, "objects", LP3)
    with pytest.raises(ValueError, match=re.escape(
            "Event.of: modality index 2 is outside [0, 2) of modalities ['speech', 'gaze']")):
        online.Event.of(0.0, 2, LP3, modalities=("speech", "gaze"))
    with pytest.raises(ValueError, match=re.escape(
            "Event.of: modality must be an integer index or a modality name, got 1.5")):
        online.Event.of(0.0, 1.5, LP3)


@pytest.mark.parametrize(("call", "message"), [
    (lambda s: online.update(s, online.Event.of(0.0, 1, LP3[:2])),
     "update: event.log_probs must be [K] = (3,) as the state's rows, got shape (2,)"),
    (lambda s: online.update(s, online.Event.of(np.zeros(2), 1, LP3)),
     "update: event.time must be a scalar (one event; jax.vmap update over a batch of "
     "events), got shape (2,)"),
    (lambda s: online.update(jax.vmap(lambda _: s)(jnp.arange(2)), online.Event.of(0, 1, LP3)),
     "update: state.log_probs must be [M, K] (one state; jax.vmap update over a batch of "
     "states), got shape (2, 4, 3)"),
    (lambda s: online.update(s, online.Event(np.float32(0), np.float32(1), LP3, np.bool_(1))),
     "update: event.modality: expected an integer modality index, got dtype float32"),
    (lambda s: online.posterior(s._replace(available=s.available[:3])),
     "posterior: state.available has M = 3 modalities, state.log_probs has M = 4"),
    (lambda s: online.posterior(s, np.ones(4)),
     "posterior: fusion must be None (the IOP) or a jaxintent.reliability.Fusion"),
])
def test_states_and_events_that_do_not_fit_are_named(call, message):
    with pytest.raises((ValueError, TypeError), match=re.escape(message)):
        call(online.init(4, 3))


def test_the_checking_mode_refuses_probabilities_in_events_and_states():
    state = online.init(4, 3)
    as_probabilities = online.Event.of(0.0, 1, np.exp(LP3))
    online.update(state, as_probabilities)    # off: accepted, as before
    with ji.checks():
        with pytest.raises(ValueError, match=re.escape(
                "update: event.log_probs look like probabilities, not log-probabilities: the "
                "row has entries in [0, 1] summing to 1")):
            online.update(state, as_probabilities)
        online.update(state, as_probabilities._replace(available=np.bool_(False)))
        bad = state._replace(log_probs=state.log_probs.at[0].set(np.exp(LP3)),
                             available=state.available.at[0].set(True))
        with pytest.raises(ValueError, match=re.escape("posterior: state.log_probs look like")):
            online.posterior(bad)
        good = online.update(state, online.Event.of(0.0, 1, LP3))
        assert_close(online.posterior(good), LP3, atol=1e-6)
        # The library's compiled posterior carries no check: the wrapper stages one.
        jaxpr = str(jax.make_jaxpr(lambda s: online.posterior(
            s, ji.reliability.weighted(np.ones(4))))(good))
        assert jaxpr.count("debug_callback[") == 1


def test_replay_inside_an_outer_jit_checks_values_in_the_checking_mode():
    events = online.Event(np.zeros(3, np.float32), np.array([0, 9, 1], np.int32),
                          np.tile(LP3, (3, 1)), np.ones(3, bool))
    inside = jax.jit(lambda e: online.replay(e, 4).log_probs)
    jax.block_until_ready(inside(events))   # off: shapes only, as before
    with ji.checks(), pytest.raises(jax.errors.JaxRuntimeError, match=re.escape(
            "events.modality: 9 at 1 is outside [0, 4)")):
        jax.block_until_ready(jax.jit(lambda e: online.replay(e, 4).log_probs)(events))
