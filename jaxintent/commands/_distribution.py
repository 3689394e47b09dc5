"""One intention distribution as ``jaxintent fuse`` and ``jaxintent speech predict`` print
it: every intention's probability, the most probable one (or the tie), entropy and score
difference, as text or JSON."""

from __future__ import annotations

import numpy as np

# Top probabilities this close (relative) are a tie: the distributions are float32, and
# fusing M rows rounds each log-probability a few units in the last place (1.2e-7 each);
# no classifier output carries a difference below this.
TIE_RTOL = 1e-5


def summarise(intentions, log_probs, key: str = "distribution") -> dict:
    """The JSON-ready summary of [K] log-probabilities over ``intentions``, the
    probabilities under ``key``.

    Floats are the float32 values, printed in full (the shortest decimal that reads back
    as the same float32): a probability floored at 1e-7 prints as 1e-07, never as 0.
    ``top`` lists the intentions sharing the highest probability (within ``TIE_RTOL``);
    ``most_probable`` is the one of them, or ``None`` when several tie.
    """
    import jax.numpy as jnp

    from jaxintent import metrics

    lp = np.asarray(log_probs, np.float32)
    p = np.exp(lp)
    top = [name for name, q in zip(intentions, p, strict=True)
           if q >= p.max() * (1 - TIE_RTOL)]
    return {key: {name: _exact(q) for name, q in zip(intentions, p, strict=True)},
            "most_probable": top[0] if len(top) == 1 else None, "top": top,
            "entropy_nats": _exact(metrics.entropy(jnp.asarray(lp))),
            "score_difference": _exact(metrics.score_difference(jnp.asarray(lp)))}


def lines(summary: dict, key: str = "distribution") -> list[str]:
    """The summary as the terminal shows it: a bar per intention, most probable first."""
    probs = summary[key]
    width = max(map(len, probs))
    out = [f"  {name:<{width}}  {p:8.4f}  {'#' * round(40 * p)}"
           for name, p in sorted(probs.items(), key=lambda kv: -kv[1])]
    top = summary["top"]
    if len(top) == 1:
        out.append(f"most probable:    {top[0]}")
    else:
        out.append(f"no single most probable intention: tie between {', '.join(top)}")
    out.append(f"entropy:          {summary['entropy_nats']:.4f} nats "
               f"(max {np.log(len(probs)):.4f})")
    out.append(f"score difference: {summary['score_difference']:.4f}")
    return out


def _exact(x) -> float:
    """A float32 value as the shortest Python float that reads back as it."""
    return float(str(np.float32(x)))
