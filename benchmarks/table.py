"""Renders the README's performance table from the JSON in ``benchmarks/results/``.

    python benchmarks/table.py                 # print the tables
    python benchmarks/table.py --write-readme  # put them between the README's markers
    python benchmarks/table.py --check         # exit 1 if the README's tables are stale
                                               # (2 if a result or the markers are missing)

For each benchmark and device (the GPU's name, else the CPU's cores and model) only the
newest result (its ``created`` stamp) is used. A headline row states what was measured and
at what size, jaxintent's figure, its peer's, the ratio (jaxintent's speed over the
peer's) and, where the benchmark measured one, how near jaxintent came to the device's
floor (copy bandwidth or dense-matmul rate). A second table lists how the figures change
with the problem size. A result lacking a field the table needs, or holding one in the
wrong shape, is an error that names its file and the field (exit status 2), so a renamed
field cannot silently drop a row; a result with nothing to compare (scikit-learn skipped at
every size, an empty list of measurements) simply has no row. Standard library only:
nothing here imports JAX.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import NamedTuple

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
README = HERE.parent / "README.md"
START = "<!-- performance table: start -->"
END = "<!-- performance table: end -->"
COMMAND = "python benchmarks/table.py --write-readme"
# Table order; a benchmark not named here is left out (there is no builder for it).
ORDER = ("fusion", "fusion-profile", "online", "svm", "gesture", "speech", "robot",
         "robot-handovers", "stress", "distributed")
# What a field held in the wrong shape raises while a row is built.
MALFORMED = (TypeError, ValueError, IndexError, ZeroDivisionError, AttributeError)


class Row(NamedTuple):
    """One line of the headline table (the device is added by ``headline_rows``)."""

    benchmark: str
    figure: str  # what is measured, with its size
    ours: str
    peer: str = ""
    peer_figure: str = ""
    ratio: str = ""  # jaxintent's speed over the peer's
    floor: str = ""  # fraction of the device's bandwidth or FLOP rate


# --- formatting ------------------------------------------------------------------------


def _si(x: float) -> str:
    for scale, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(x) >= scale:
            return f"{x / scale:.3g}{prefix} "
    return f"{x:.3g} "


def _rate(x: float, unit: str) -> str:
    return f"{_si(float(x))}{unit}/s"


def _seconds(t: float) -> str:
    t = float(t)
    if t >= 1:
        return f"{t:.3g} s"
    if t >= 1e-3:
        return f"{t * 1e3:.3g} ms"
    return f"{t * 1e6:.3g} µs"


def _ratio(x: float) -> str:
    x = float(x)
    if not math.isfinite(x) or x <= 0:
        raise ValueError(f"not a speed ratio: {x}")
    return f"{x:.0f}×" if x >= 100 else f"{x:.3g}×"


def _percent(fraction: float, of: str) -> str:
    pct = 100 * float(fraction)
    return f"{pct:.0f}% of {of}" if pct >= 10 else f"{pct:.1f}% of {of}"


def _count(n: int) -> str:
    """``1e6`` for a power of ten from 1000 up, else ``9,999``."""
    n = int(n)
    exp = round(math.log10(n)) if n > 0 else 0
    return f"1e{exp}" if n >= 1000 and n == 10**exp else f"{n:,}"


def device_name(machine: dict) -> str:
    """The GPU's name where JAX ran on one, else ``CPU <cores> cores (<model>)``."""
    backend = machine.get("jax_backend")
    gpus = [str(g).split(",")[0].split(" (")[0].strip() for g in machine.get("gpus") or []]
    if gpus and backend in (None, "gpu", "cuda", "rocm"):
        names = sorted(set(gpus))
        if len(names) == 1:
            return names[0] if len(gpus) == 1 else f"{len(gpus)}× {names[0]}"
        return " + ".join(names)
    if backend not in (None, "cpu") and machine.get("jax_devices"):
        return str(machine["jax_devices"][0])
    model = str(machine.get("cpu_model", ""))
    model = re.sub(r"\((R|TM|tm)\)|\bCPU\b|\bProcessor\b|@.*$|\b\d+-Core\b", " ", model)
    model = " ".join(model.split())
    cores = machine.get("cpu_count")
    label = f"CPU {cores} cores" if cores else "CPU"
    return f"{label} ({model})" if model else label


# --- reading the results ---------------------------------------------------------------


def load_results(results: Path) -> list[dict]:
    """Every benchmark record (a JSON object with ``benchmark``) under ``results``."""
    records = []
    for path in sorted(Path(results).glob("*.json")):
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            print(f"table.py: skipping {path.name}: {e}", file=sys.stderr)
            continue
        if isinstance(record, dict) and isinstance(record.get("benchmark"), str):
            record["_file"] = path.name
            records.append(record)
    return records


def _stamp(record: dict) -> tuple[str, str]:
    """What orders records in time: ``created``, then the file name."""
    return str(record.get("created", "")), record.get("_file", "")


def newest(records: Iterable[dict]) -> dict[tuple[str, str], dict]:
    """The newest record (by ``created``, then file name) of each (benchmark, device)."""
    best: dict[tuple[str, str], dict] = {}
    for record in records:
        machine = record.get("machine") if isinstance(record.get("machine"), dict) else {}
        key = (record["benchmark"], device_name(machine))
        if key not in best or _stamp(record) > _stamp(best[key]):
            best[key] = record
    return best


def newest_of(records: Iterable[dict], benchmark: str, gpu: bool) -> dict | None:
    """The newest record of ``benchmark`` measured with JAX on a GPU (``gpu``) or not."""
    chosen = [r for r in records if r["benchmark"] == benchmark
              and (r.get("machine", {}).get("jax_backend") == "gpu") == gpu]
    return max(chosen, key=_stamp, default=None)


class BadResult(Exception):
    """A benchmark result lacks a field the table needs, or holds one in the wrong shape."""


def _from(record: dict, build: Callable[[dict], list]) -> list:
    """``build(record)``, with a missing or malformed field reported by file and key."""
    where = f"{record['_file']} ({record['benchmark']} result)"
    try:
        return build(record)
    except KeyError as e:
        raise BadResult(f"{where}: no field {e.args[0]!r}; a field renamed in the benchmark "
                        "must be renamed in benchmarks/table.py too") from None
    except MALFORMED as e:
        raise BadResult(f"{where}: a field has the wrong shape: {type(e).__name__}: {e}"
                        ) from None


# --- per benchmark: headline rows ------------------------------------------------------


def _default_fusion_rows(record: dict) -> list[dict]:
    rows = [r for r in record["rows"] if r["implementation"] == "default"]
    return sorted(rows, key=lambda r: r["n"])


def _fusion(record: dict) -> list[Row]:
    rows = _default_fusion_rows(record)
    if not rows:
        return _evaluate_subsets(record)
    r = rows[-1]
    return [Row("fusion", f"fuse {record['subsets']} subsets (M={record['M']}, "
                f"K={record['K']}), N={_count(r['n'])}",
                _rate(r["jax_examples_per_s"], "ex"), "numpy",
                _rate(r["numpy_examples_per_s"], "ex"), _ratio(r["ratio_vs_numpy"]),
                _floor(r, "fraction_of_copy_bandwidth", "copy bandwidth")),
            *_evaluate_subsets(record)]


def _evaluate_rows(record: dict) -> list[dict]:
    # Results written before `evaluate_subsets` was measured have no `evaluate_rows`.
    return sorted(record.get("evaluate_rows") or [], key=lambda r: r["n"])


def _evaluate_large(record: dict) -> list[Row]:
    # Measured on accelerators only, alone (its peers would take minutes at this N).
    r = record.get("evaluate_large")
    if not r or "error" in r:
        return []
    return [Row("fusion", f"metrics of {record['subsets']} subsets (`evaluate_subsets`, "
                f"summaries only, chunk {r['chunk']:,}), N={_count(r['n'])}",
                _rate(r["examples_per_s"], "ex"),
                floor=_floor(r, "fraction_of_copy_bandwidth", "copy bandwidth"))]


def _evaluate_subsets(record: dict) -> list[Row]:
    rows = _evaluate_rows(record)
    if not rows:
        return _evaluate_large(record)
    r = rows[-1]
    figure = (f"metrics of {record['subsets']} subsets without [S, N, K] "
              f"(`evaluate_subsets`), N={_count(r['n'])}")
    ours = _rate(r["jax_examples_per_s"], "ex")
    floor = _floor(r, "fraction_of_copy_bandwidth", "copy bandwidth")
    return [Row("fusion", figure, ours, "numpy (chunked, BLAS)",
                _rate(r["numpy_examples_per_s"], "ex"), _ratio(r["ratio_vs_numpy"]), floor),
            Row("fusion", figure, ours, "`fuse_subsets` + `metrics`",
                _rate(r["materialising_examples_per_s"], "ex"),
                _ratio(r["ratio_vs_materialising"]), floor),
            *_evaluate_large(record)]


def _floor(row: dict, key: str, of: str) -> str:
    """The share of the device's floor; empty where the benchmark could not measure it."""
    return "" if row[key] is None else _percent(row[key], of)


def _online(record: dict) -> list[Row]:
    lat, shape = record["latency"], f"M={record['M']}, K={record['K']}"
    rows = [Row("online", f"`update` + `posterior`, batch 1 ({shape})", _seconds(lat["jax_s"]),
                "numpy", _seconds(lat["numpy_s"]), _ratio(lat["ratio_vs_numpy"]))]
    if "jax_one_jit_s" in lat:
        rows.append(Row("online", f"`step` (both in one jit), batch 1 ({shape})",
                        _seconds(lat["jax_one_jit_s"]), "numpy", _seconds(lat["numpy_s"]),
                        _ratio(lat["numpy_s"] / lat["jax_one_jit_s"])))
    batched = sorted(record["rows"], key=lambda r: r["batch"])[-1:]
    rows += [Row("online", f"batched `update`, B={_count(r['batch'])} states",
                 _rate(r["jax_updates_per_s"], "upd"), "numpy (in place)",
                 _rate(r["numpy_updates_per_s"], "upd"), _ratio(r["ratio_vs_numpy"]))
             # No floor: against a same-size copy measured beside it the update's share
             # swings around 100 % on a shared CPU (the JSON keeps it).
             for r in batched]
    replays = sorted(record["replay_rows"], key=lambda r: r["episodes"])[-1:]
    return rows + [Row("online", f"`replay_batch`, {_count(r['episodes'])} episodes × "
                       f"{r['events'] // r['episodes']} events",
                       _rate(r["jax_events_per_s"], "events"), "numpy (no loop over events)",
                       _rate(r["numpy_events_per_s"], "events"), _ratio(r["ratio_vs_numpy"]))
                   for r in replays]


def _svm(record: dict) -> list[Row]:
    # Rows without `fit_speedup` are sizes where scikit-learn was skipped (too slow).
    rows = sorted((r for r in record["rows"] if "fit_speedup" in r), key=lambda r: r["samples"])
    if not rows:
        return []
    r = rows[-1]
    shape = f", {record['classes']} classes, {record['features']} features"

    def fit():
        return Row("svm", f"fit with 5-fold Platt scaling, {r['samples']:,} samples{shape}",
                   _seconds(r["jax_fit_s"]), "scikit-learn `SVC`", _seconds(r["sklearn_fit_s"]),
                   _ratio(r["sklearn_fit_s"] / r["jax_fit_s"]))

    def predict():
        return Row("svm", f"predict probabilities, {r['samples']:,} samples",
                   _seconds(r["jax_predict_s"]), "scikit-learn `SVC`",
                   _seconds(r["sklearn_predict_s"]),
                   _ratio(r["sklearn_predict_s"] / r["jax_predict_s"]))
    return [fit(), predict()]


def _gesture(record: dict) -> list[Row]:
    def fit():
        t = record["fit_s"]
        return Row("gesture", f"fit mixture of interaction primitives, {record['demos']} demos",
                   _seconds(t["jaxintent"]), "numpy/scipy", _seconds(t["numpy_scipy"]),
                   _ratio(t["numpy_scipy"] / t["jaxintent"]))

    def condition(r):
        return Row("gesture",
                   f"condition on end point, [{record['time_samples']}, 7] trajectories, "
                   f"N={_count(r['n'])}",
                   _rate(r["jax_trajectories_per_s"], "traj"), "numpy/scipy",
                   _rate(r["numpy_trajectories_per_s"], "traj"), _ratio(r["ratio_vs_numpy"]),
                   _floor(r, "fraction_of_copy_bandwidth", "copy bandwidth"))
    conditioning = sorted(record["conditioning"], key=lambda r: r["n"])
    return [fit()] + [condition(r) for r in conditioning[-1:]]


def _torch(record: dict) -> str:
    device = str(record["torch_device"]).split(":")[0]
    if device == "cuda":
        return "PyTorch (CUDA)"
    threads = record["torch_threads"]
    return f"PyTorch (CPU, {threads} threads)" if threads else "PyTorch"


def _torch_form(peer: str, r: dict) -> str:
    """The peer and, where the row holds the best of eager and ``torch.compile``
    (``torch_best``; older results were eager only), which form that was."""
    if r.get("torch_best") is None:
        return peer
    if r["torch_best"] == "compiled":
        form = "`torch.compile`"
    elif r["torch_compiled"]["status"] == "measured":
        form = "eager: faster than `torch.compile`"
    else:
        form = "eager"
    return f"{peer[:-1]}, {form})" if peer.endswith(")") else f"{peer} ({form})"


def _speech(record: dict) -> list[Row]:
    peer = _torch(record)

    def infer(r):
        best = r.get("torch_best") is not None
        t = r["torch_best_s"] if best else r["torch_s"]
        rate = r["torch_best_clips_per_s"] if best else r["torch_clips_per_s"]
        return Row("speech", f"MFCC + `{r['model']}` inference, batch {r['batch']:,}",
                   _rate(r["jax_clips_per_s"], "clips"), _torch_form(peer, r),
                   _rate(rate, "clips"), _ratio(t / r["jax_s"]),
                   _floor(r, "jax_floor_fraction", "matmul rate"))

    def train(r):
        t = r["torch_step_s"] if r.get("torch_best") is None else r["torch_best_step_s"]
        return Row("speech", f"`{r['model']}` training step, batch {r['batch']:,}",
                   _seconds(r["jax_step_s"]), _torch_form(peer, r), _seconds(t),
                   _ratio(t / r["jax_step_s"]))
    return ([infer(r) for r in _by_model_and_batch(record["inference"])]
            + [train(r) for r in _by_model_and_batch(record["training"])])


def _by_model_and_batch(rows: list) -> list:
    return sorted(rows, key=lambda r: (str(r["model"]), str(r["batch"]).zfill(12)))


def _fusion_profile(record: dict) -> list[Row]:
    # Kernels grouped by the JAX operation XLA named them after, largest share first.
    shares: collections.Counter[str] = collections.Counter()
    for k in record["kernels"]:
        shares[k["operation"] or k["kernel"]] += float(k["share"])
    top = shares.most_common(3)
    return [Row("fusion-profile", f"where `evaluate_subsets` spends its time, "
                f"N={_count(record['n'])} (chunk {record['chunk']:,})",
                f"{_seconds(record['kernel_s'])} in {len(record['kernels'])} kernels; "
                + ", ".join(f"{op} {share:.0%}" for op, share in top))]


def _robot_best(record: dict) -> tuple[dict, dict]:
    rows = record["rows"]
    mjx = max((r for r in rows if r["backend"] == "mjx"), key=lambda r: r["env_steps_per_s"])
    c = max((r for r in rows if r["backend"] == "rollout"),
            key=lambda r: r["physics_env_steps_per_s"])
    return mjx, c


def _robot(record: dict) -> list[Row]:
    best = record["best_env_steps_per_s"]
    mjx, c = _robot_best(record)
    # `threads` is null where os.cpu_count() could not tell.
    threads = f", {c['threads']} threads" if c["threads"] else ""
    return [Row("robot",
                f"MJX handover simulation, {record['steps_per_episode']:,} steps/episode "
                f"(batch: MJX {mjx['batch']:,}, rollout {c['batch']:,})",
                _rate(best["mjx"], "env-steps"),
                f"MuJoCo C `mujoco.rollout` (physics only{threads})",
                _rate(best["rollout"], "env-steps"), _ratio(record["mjx_over_rollout"]))]


def _robot_handovers(record: dict) -> list[Row]:
    return [Row("robot-handovers",
                f"plan + simulate {record['episodes']:,} handovers, "
                f"{record['steps']:,} steps each",
                f"{_seconds(record['total_s'])} "
                f"({_rate(record['env_steps_per_s'], 'env-steps')} simulating)")]


# stress.json's stages as the table names them, in the order they run.
STRESS_STAGES = (("train", "training"), ("pool", "pools"), ("plan", "planning"),
                 ("simulate_compile", "compiling"), ("simulate", "simulating"),
                 ("evaluate", "evaluating"))


def _stress(record: dict) -> list[Row]:
    t = record["timing_s"]
    # A stage that took no time (MuJoCo C compiles nothing) is left out.
    stages = ", ".join(f"{name} {_seconds(t[key])}" for key, name in STRESS_STAGES
                       if t.get(key)) or "no stage ended"
    if not record.get("complete", True):  # stopped at its limit, or failed: how far it got
        how = (f"exited with status {record['exit_code']}" if "exit_code" in record
               else "stopped before it ended")
        return [Row("stress", f"`{record['command']}` {how}",
                    f"{stages}; last written {_seconds(record['wall_s'])} in")]
    return [Row("stress", f"`{record['command']}` end to end "
                f"({record['simulation']['handovers']:,} handovers simulated)",
                f"{_seconds(record['wall_s'])}: {stages}")]


def _distributed(record: dict) -> list[Row]:
    rows = {(r["processes"], r["devices_per_process"]): r for r in record["rows"]
            if "failed" not in r and "skipped" not in r}
    base = rows[(1, 1)]
    skipped = [r for r in record["rows"] if "skipped" in r]
    if len(rows) == 1 and skipped:  # e.g. a one-GPU machine: the peer alone, and why
        h, s = base["handovers"], base["subsets"]
        why = f"no other configuration ran ({skipped[0]['skipped']})"
        return [Row("distributed", f"MJX handovers, B={h['batch']:,}, 1 process × 1 device",
                    _rate(h["env_steps_per_s"], "env-steps"), why),
                Row("distributed", f"`evaluate_subsets_sharded`, N={_count(s['examples'])}, "
                    "1 process × 1 device", _rate(s["examples_per_s"], "ex"), why)]
    out = []
    for (p, d), r in sorted(rows.items()):
        if (p, d) == (1, 1):
            continue
        layout = f"{p} process{'es' if p > 1 else ''} × {d} device{'s' if d > 1 else ''}"
        h, s = r["handovers"], r["subsets"]
        out += [Row("distributed", f"MJX handovers, B={h['batch']:,}, {layout}",
                    _rate(h["env_steps_per_s"], "env-steps"), "1 process × 1 device",
                    _rate(base["handovers"]["env_steps_per_s"], "env-steps"),
                    _ratio(h["speedup"])),
                Row("distributed", f"`evaluate_subsets_sharded`, N={_count(s['examples'])}, "
                    f"{layout}", _rate(s["examples_per_s"], "ex"), "1 process × 1 device",
                    _rate(base["subsets"]["examples_per_s"], "ex"), _ratio(s["speedup"]))]
    return out


HEADLINES: dict[str, Callable[[dict], list[Row]]] = {
    "fusion": _fusion, "online": _online, "svm": _svm, "gesture": _gesture, "speech": _speech,
    "fusion-profile": _fusion_profile, "robot": _robot, "robot-handovers": _robot_handovers,
    "stress": _stress, "distributed": _distributed}


# --- per benchmark: scaling ------------------------------------------------------------


def _series(points: Iterable[tuple[str, str]], label: str) -> str:
    """``label=a: x, b: y, …`` from (size, figure) pairs; empty if there are fewer than 2."""
    points = list(points)
    if len(points) < 2:
        return ""
    first, *rest = points
    return ", ".join([f"{label}={first[0]}: {first[1]}", *(f"{s}: {f}" for s, f in rest)])


def _scaling(record: dict) -> list[tuple[str, str]]:
    """(benchmark and what, series) pairs of one record."""
    name = record["benchmark"]
    out = []

    def add(what, rows, size, figure, label):
        series = _series([(size(r), figure(r)) for r in rows], label)
        if series:
            out.append((f"{name}: {what}", series))

    def with_ratio(rate, unit, ratio):
        return lambda r: f"{_rate(r[rate], unit)} ({_ratio(r[ratio])})"

    if name == "fusion":
        add("examples/s (× numpy)", _default_fusion_rows(record), lambda r: _count(r["n"]),
            with_ratio("jax_examples_per_s", "ex", "ratio_vs_numpy"), "N")
        add("`evaluate_subsets` examples/s (× numpy)", _evaluate_rows(record),
            lambda r: _count(r["n"]), with_ratio("jax_examples_per_s", "ex", "ratio_vs_numpy"),
            "N")
        sweep = [r for r in record.get("evaluate_chunk_sweep") or [] if "error" not in r]
        if sweep:
            add(f"`evaluate_subsets` examples/s at N={_count(sweep[0]['n'])}, by chunk", sweep,
                lambda r: f"{r['chunk']:,}",
                lambda r: f"{_rate(r['examples_per_s'], 'ex')} "
                          f"({_percent(r['fraction_of_copy_bandwidth'], 'copy bandwidth')})",
                "chunk")
    elif name == "online":
        add("batched updates/s (× numpy)", sorted(record["rows"], key=lambda r: r["batch"]),
            lambda r: _count(r["batch"]), with_ratio("jax_updates_per_s", "upd",
                                                     "ratio_vs_numpy"), "B")
    elif name == "gesture":
        add("conditioned trajectories/s (× numpy)",
            sorted(record["conditioning"], key=lambda r: r["n"]), lambda r: _count(r["n"]),
            with_ratio("jax_trajectories_per_s", "traj", "ratio_vs_numpy"), "N")
    elif name == "svm":
        add("fit time (× scikit-learn)", sorted(record["rows"], key=lambda r: r["samples"]),
            lambda r: f"{r['samples']:,}",
            lambda r: _seconds(r["jax_fit_s"]) + (f" ({_ratio(r['fit_speedup'])})"
                                                  if "fit_speedup" in r else ""), "samples")
    elif name == "robot":
        rows = sorted(record["rows"], key=lambda r: r["batch"])
        add("MJX env-steps/s", [r for r in rows if r["backend"] == "mjx"],
            lambda r: f"{r['batch']:,}", lambda r: _rate(r["env_steps_per_s"], "env-steps"),
            "batch")
        add("`mujoco.rollout` physics env-steps/s",
            [r for r in rows if r["backend"] == "rollout"], lambda r: f"{r['batch']:,}",
            lambda r: _rate(r["physics_env_steps_per_s"], "env-steps"), "batch")
    return out


# --- the tables ------------------------------------------------------------------------


def _order(key: tuple[str, str]) -> tuple:
    benchmark, device = key
    return (not device.startswith("CPU"), device, ORDER.index(benchmark))


def _markdown(header: list[str], rows: list[list[str]]) -> list[str]:
    def line(cells):
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"
    return [line(header), "| " + " | ".join("---" for _ in header) + " |",
            *(line(r) for r in rows)]


def headline_rows(results: Path) -> list[list[str]]:
    """The headline table's cells, one list per row, from the newest records.

    Raises:
      BadResult: naming the JSON file and the field it lacks (or holds in the wrong shape).
    """
    chosen = newest(load_results(results))
    rows = []
    for key in sorted((k for k in chosen if k[0] in HEADLINES), key=_order):
        for r in _from(chosen[key], HEADLINES[key[0]]):
            peer = f"{r.peer}: {r.peer_figure}" if r.peer and r.peer_figure else r.peer
            rows.append([key[1], r.benchmark, r.figure, r.ours, peer, r.ratio, r.floor])
    return rows


def scaling_rows(results: Path) -> list[list[str]]:
    """The scaling table's cells: device, benchmark and what, the series."""
    chosen = newest(load_results(results))
    return [[key[1], what, series] for key in sorted((k for k in chosen if k[0] in HEADLINES),
                                                     key=_order)
            for what, series in _from(chosen[key], _scaling)]


def render(results: Path = RESULTS) -> str:
    """Both tables as Markdown, with the line naming the command that made them."""
    lines = [f"Generated by `{COMMAND}` from the newest JSON of each benchmark and device in "
             "`benchmarks/results/`. Ratio: jaxintent's speed over the peer's (above 1× "
             "jaxintent is faster), both measured in the same process on the same machine; "
             "floor: the share of the device's measured copy bandwidth or dense-matmul rate "
             "jaxintent reached.", ""]
    lines += _markdown(["Device", "Benchmark", "Figure", "jaxintent", "Peer", "Ratio", "Floor"],
                       headline_rows(results))
    scaling = scaling_rows(results)
    if scaling:
        lines += ["", "How the figures change with the problem size:", ""]
        lines += _markdown(["Device", "Benchmark", "Scaling"], scaling)
    return "\n".join(lines) + "\n"


# --- the README ------------------------------------------------------------------------


class MarkersMissing(Exception):
    """The README lacks a block's markers."""


class Block(NamedTuple):
    """A README block a script renders (this one's tables, ``scaling.py``, ``goals.py``):
    the text ``render(results)`` returns goes between the ``start`` and ``end`` marker
    lines, each on a line of its own."""

    start: str
    end: str
    render: Callable[[Path], str]
    doc: str      # the script's docstring: its first paragraph describes the command
    what: str     # what the block holds, in messages ("the performance table")
    command: str  # the command that writes the block

    def _split(self, text: str, readme: Path) -> tuple[str, str, str]:
        start, end = text.find(self.start), text.find(self.end)
        if start < 0 or end < start:
            raise MarkersMissing(
                f"{readme} lacks the markers of {self.what}: add a line `{self.start}` and, "
                f"below it, a line `{self.end}` where it belongs, then run `{self.command}`")
        cut = start + len(self.start)
        return text[:cut], text[cut:end], text[end:]

    def _body(self, results: Path) -> str:
        return "\n" + self.render(results).rstrip("\n") + "\n"

    def write_readme(self, readme: Path = README, results: Path = RESULTS) -> bool:
        """Puts the block between the README's markers; returns whether the file changed.

        Raises:
          MarkersMissing: naming the README and the marker lines to add.
          BadResult: naming the JSON file and the field it lacks.
        """
        text = Path(readme).read_text()
        head, _, tail = self._split(text, readme)
        new = head + self._body(results) + tail
        if new != text:
            Path(readme).write_text(new)
        return new != text

    def readme_is_current(self, readme: Path = README, results: Path = RESULTS) -> bool:
        """Whether :meth:`write_readme` would leave the README as it is."""
        _, body, _ = self._split(Path(readme).read_text(), readme)
        return body == self._body(results)

    def main(self, argv: list[str] | None = None) -> int:
        """Print the block, or ``--write-readme``, or ``--check`` (exit 1 if stale); exit 2
        when the README lacks the markers or a result file is malformed."""
        p = argparse.ArgumentParser(description=self.doc.split("\n\n")[0])
        action = p.add_mutually_exclusive_group()
        action.add_argument("--write-readme", action="store_true",
                            help=f"replace {self.what} between the README's markers")
        action.add_argument("--check", action="store_true",
                            help=f"exit 1 if the README's copy of {self.what} is stale")
        p.add_argument("--results", type=Path, default=RESULTS, help="folder of the JSON results")
        p.add_argument("--readme", type=Path, default=README, help="the README to write or check")
        args = p.parse_args(argv)
        try:
            if args.write_readme:
                changed = self.write_readme(args.readme, args.results)
                print(f"{'updated' if changed else 'unchanged'}: {args.readme}")
            elif args.check:
                if not self.readme_is_current(args.readme, args.results):
                    print(f"{args.readme}: {self.what} differs from the JSON in "
                          f"{args.results}; run `{self.command}`", file=sys.stderr)
                    return 1
                print(f"{args.readme}: {self.what} matches {args.results}")
            else:
                print(self.render(args.results).rstrip("\n"))
        except (MarkersMissing, BadResult) as e:
            print(f"{Path(self.command.split()[1]).name}: {e}", file=sys.stderr)
            return 2
        return 0


BLOCK = Block(START, END, render, __doc__, "the performance table", COMMAND)
write_readme, readme_is_current, main = BLOCK.write_readme, BLOCK.readme_is_current, BLOCK.main


if __name__ == "__main__":
    sys.exit(main())
