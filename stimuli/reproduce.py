"""The whole pre-study pipeline of the paper in one run (``transition-study reproduce``).

Library -> candidate transitions -> reference-rater labels (synthetic, marked) -> weight fit
(Table 1) and the fitted nu -> leave-one-out and transfer test -> nu sweep -> cost-matrix images
(Fig. 1-3) -> stimulus pairs and instruction examples (BVH + player JSON + manifest) -> an HTML
report with PNG figures beside it and ``results.json`` with every number.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
import numpy.typing as npt
import pandas as pd

from stimuli.activity import trim_idle
from stimuli.clips import clip_cut_frame
from stimuli.cost import cost_matrix
from stimuli.crossval import leave_one_out, nu_sweep, transfer_test
from stimuli.errors import StimuliError
from stimuli.figures import (
    cost_matrix_figure,
    deviation_histogram,
    figure_png,
    nu_sweep_figure,
)
from stimuli.fitting import FitResult, fit_nu, fit_weights
from stimuli.images import cost_matrix_image
from stimuli.labels import LabelledTransition, save_labels
from stimuli.library import library_files, load_library
from stimuli.motion import Motion
from stimuli.proposals import motion_kind, propose_candidates
from stimuli.rater import RATER_NAME, rate_candidates
from stimuli.render import render_cut
from stimuli.search import Transition
from stimuli.stimulus_pairs import (
    StimulusClip,
    code_version,
    instruction_examples,
    stimulus_pair,
    write_stimulus_set,
)
from stimuli.synthetic import synthetic_motion
from stimuli.weights import OPTIMIZED, ORIGINAL

log = logging.getLogger(__name__)
MAX_IMAGE_PX = 480
Step = Callable[[str], None]


@dataclass(slots=True)
class Inputs:
    """The motions of a run and where they come from."""

    training: dict[str, Motion]
    held_out: Motion
    dance: Motion
    walk: Motion
    sources: dict[str, Path | None] = field(default_factory=dict)
    description: str = ""


def _longest(motions: Mapping[str, Motion], kinds: tuple[str, ...]) -> Motion | None:
    found = [m for n, m in motions.items() if motion_kind(n) in kinds]
    return max(found, key=lambda m: m.n_frames) if found else None


def library_inputs(directory: Path, fps: float = 30.0) -> Inputs:
    """Training clips, held-out clip (another performer/skeleton), dance and walk from a folder.

    The held-out motion is the first clip whose skeleton differs from the majority (the CMU
    salsa in ``../shared/mocap``), else the longest clip of another kind than the dance.
    """
    files = library_files(directory)
    motions = load_library(
        directory, fps=fps, progress=lambda k, n, name: log.info("loaded %d/%d %s", k, n, name)
    )
    names = list(motions)
    ref = max(
        names,
        key=lambda n: sum(motions[n].skeleton.same_structure(motions[o].skeleton) for o in names),
    )
    others = [n for n in names if not motions[n].skeleton.same_structure(motions[ref].skeleton)]
    training = {n: m for n, m in motions.items() if n not in others}
    dance = _longest(training, ("dance", "salsa"))
    if dance is None:
        dance = max(training.values(), key=lambda m: m.n_frames)
    if others:
        held_name = next((n for n in others if "salsa" in n), others[0])
        held = motions[held_name]
    else:
        cand = [n for n in training if n != dance.name]
        if not cand:
            raise StimuliError(f"{directory}: need at least two clips (training and held-out)")
        held_name = max(cand, key=lambda n: training[n].n_frames)
        held = training.pop(held_name)
    walk = _longest(training, ("walk",)) or max(training.values(), key=lambda m: m.n_frames)
    # the dance's still start and end would hold the trivially cheapest "transitions";
    # the paper's stimuli are cut from dancing (its name records the frame span kept)
    dance = trim_idle(dance)
    return Inputs(
        training=training,
        held_out=held,
        dance=dance,
        walk=walk,
        sources={n: files[n] for n in motions},
        description=f"{len(motions)} BVH files from {directory}",
    )


def generated_inputs(fps: float = 30.0) -> Inputs:
    """Generated motion: walks, runs, a dance and gestures; held out: a dance of another style."""
    spec = [
        ("walk", 0, 12.0),
        ("walk", 1, 8.0),
        ("run", 0, 6.0),
        ("run", 1, 5.0),
        ("dance", 0, 30.0),
        ("gesture", 0, 5.0),
        ("gesture", 1, 4.0),
    ]
    training = {}
    for kind, seed, dur in spec:
        m = synthetic_motion(kind, seed=seed, duration_s=dur, fps=fps)  # type: ignore[arg-type]
        training[m.name] = m
    held = synthetic_motion(
        "dance", seed=7, duration_s=15.0, fps=fps, tempo_bpm=96.0, energy=1.3, height_m=1.62
    )
    return Inputs(
        training=training,
        held_out=held,
        dance=training["synthetic-dance-0"],
        walk=training["synthetic-walk-0"],
        sources=dict.fromkeys([*training, held.name]),
        description="generated motion (stimuli.synthetic_motion: walks, runs, dance, gestures)",
    )


def _pool(
    d: npt.NDArray[Any], marks: list[Transition]
) -> tuple[npt.NDArray[Any], list[Transition], int]:
    """Block-minimum downsampling to at most MAX_IMAGE_PX a side (keeps the dark valleys)."""
    s = max(1, math.ceil(max(d.shape) / MAX_IMAGE_PX))
    if s == 1:
        return d, marks, 1
    n, m = (d.shape[0] // s) * s, (d.shape[1] // s) * s
    pooled = d[:n, :m].reshape(n // s, s, m // s, s).min(axis=(1, 3))
    scaled = [
        Transition(min(t.i // s, pooled.shape[0] - 1), min(t.j // s, pooled.shape[1] - 1), t.cost)
        for t in marks
    ]
    return pooled, scaled, s


def write_matrix_png(
    d: npt.NDArray[Any],
    marks: list[Transition],
    path: Path,
    *,
    fps: float,
    clip: str,
    weights: str,
    nu: float,
    raw: bool = False,
) -> dict[str, Any]:
    """Write the cost matrix as a labelled figure (axes in frames and seconds, colour bar,
    the first mark annotated; :func:`stimuli.figures.cost_matrix_figure`) and, with ``raw``,
    the bare pooled pixel map beside it as ``*_raw.png``; returns min, max, files, size."""
    arr = np.asarray(d, dtype=np.float64)
    fig = cost_matrix_figure(
        arr,
        fps=fps,
        a_name=clip,
        b_name=clip,
        weights_name=weights,
        nu=nu,
        chosen=marks[0] if marks else None,
        others=marks[1:],
        title=f"Cost matrix of {clip} with itself",
    )
    png = figure_png(fig)
    path.write_bytes(png)
    info: dict[str, Any] = {
        "file": path.name,
        "min": float(arr.min()),
        "max": float(arr.max()),
        "shape": list(arr.shape),
        "bytes": len(png),
        "pool": 1,
        "raw_file": None,
    }
    if raw:
        pooled, scaled, s = _pool(arr, marks)
        raw_png, _, _ = cost_matrix_image(pooled, marks=scaled)
        raw_path = path.with_name(f"{path.stem}_raw.png")
        raw_path.write_bytes(raw_png)
        info.update(raw_file=raw_path.name, pool=s)
    return info


def _histogram_png(counts: Mapping[int, int], path: Path, title: str) -> None:
    path.write_bytes(figure_png(deviation_histogram(dict(counts), title=title)))


def _sweep_png(rows: list[dict[str, Any]], path: Path, title: str) -> None:
    path.write_bytes(figure_png(nu_sweep_figure(rows, title=title)))


def _counts(series: pd.Series) -> dict[int, int]:
    return {int(str(k)): int(v) for k, v in series.items()}


def _t(t: Transition) -> dict[str, Any]:
    return {"i": t.i, "j": t.j, "cost": t.cost}


def _fit_json(fit: FitResult) -> dict[str, Any]:
    return {
        "weights": dict(fit.weights.weights),
        "raw": dict(fit.raw),
        "nu": fit.design.nu,
        "residual": fit.residual,
        "zeroed": list(fit.zeroed),
        "auc_fitted": fit.auc,
        "auc_original": fit.auc_original,
        "n_labels": len(fit.design.labels),
        "n_bad": int(fit.design.b.sum()),
        "table": fit.table(),
    }


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        return f if math.isfinite(f) else None
    return value


def _proposal_progress() -> Callable[[int, int], None]:
    """Log the candidate search's progress (cost cells) about every 10 %."""
    last = [-1]

    def report(done: int, total: int) -> None:
        tenth = 10 * done // max(total, 1)
        if tenth != last[0]:
            last[0] = tenth
            log.info("proposals: %.3g of %.3g cost cells searched", done, total)

    return report


def reproduce(
    directory: str | Path | None, out_dir: str | Path, *, fps: float = 30.0, raw: bool = False
) -> dict[str, Any]:
    """The paper's whole pre-study pipeline on a BVH folder (``None``: generated motion).

    Writes ``out_dir``/report.html, results.json, labels.csv, the fitted weight files, the
    figures and the stimuli, and returns the results (the same numbers as results.json).
    Frame rate ``fps`` (frames per second) is the rate every clip is resampled to; ``raw``
    also keeps each cost matrix as a bare pixel map (``figures/*_raw.png``). Works from a
    notebook (``stimuli.reproduce("mocap/", "out/")``); ``transition-study reproduce`` calls it.
    """
    directory = Path(directory) if directory is not None else None
    out_dir = Path(out_dir)
    start = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = out_dir / "figures"
    figs.mkdir(exist_ok=True)
    timings: dict[str, float] = {}
    last = [start]

    def step(name: str) -> None:
        now = time.perf_counter()
        timings[name] = round(now - last[0], 3)
        last[0] = now
        log.info("done: %s (%.1f s; %.1f s in all)", name, timings[name], now - start)

    inp = library_inputs(directory, fps) if directory is not None else generated_inputs(fps)
    step("load")
    mot = inp.training
    cands = propose_candidates(mot, progress=_proposal_progress())
    labels: list[LabelledTransition] = rate_candidates([c[:4] for c in cands], mot)
    save_labels(labels, out_dir / "labels.csv")
    step("propose and rate")

    fit = fit_weights(labels, mot, name="fitted")
    nufit = fit_nu(labels, mot, name="fitted-nu")
    fit.weights.save(out_dir / "fitted-weights.toml")
    nufit.best.weights.save(out_dir / "fitted-nu-weights.toml")
    step("fit")

    def loo_progress(k: int, n: int) -> None:
        if k % 25 == 0 or k == n:
            log.info("leave-one-out: %d/%d", k, n)

    loo = leave_one_out(labels, mot, progress=loo_progress)
    hist = _counts(loo.histogram())
    _histogram_png(hist, figs / "loo_histogram.png", "Leave-one-out deviation")
    step("leave-one-out")
    transfer = transfer_test(loo.weight_sets, inp.held_out, fit.weights)
    tdev = transfer.table["deviation_frames"].astype(int).value_counts().sort_index()
    _histogram_png(
        _counts(tdev),
        figs / "transfer_histogram.png",
        f"Transfer test on {inp.held_out.name}",
    )
    step("transfer test")

    dance = inp.dance
    sweeps: dict[str, list[dict[str, Any]]] = {}
    for w in (fit.weights, OPTIMIZED):
        df = nu_sweep(dance, weights=w)
        sweeps[w.name] = [
            {str(k): (float(v) if k in ("nu", "cost") else int(v)) for k, v in r.items()}
            for r in df.to_dict("records")
        ]
    _sweep_png(
        sweeps[fit.weights.name],
        figs / "nu_sweep.png",
        f"Global minimum vs nu ({dance.name}, fitted weights)",
    )
    images: dict[str, Any] = {}
    for nu in (0.1, 10.0):
        d = cost_matrix(dance, weights=fit.weights, nu=nu)
        from stimuli.search import optimal_transition

        best = optimal_transition(dance, weights=fit.weights, nu=nu)
        images[f"nu_{nu:g}"] = {
            **write_matrix_png(
                d,
                [best],
                figs / f"fig2_nu_{nu:g}.png",
                fps=dance.fps,
                clip=dance.name,
                weights=fit.weights.name,
                nu=nu,
                raw=raw,
            ),
            "optimum": _t(best),
            "nu": nu,
        }
    step("nu sweep")

    sets = [ORIGINAL, OPTIMIZED, fit.weights]
    pair = stimulus_pair(dance, weight_sets=sets)
    chosen = {c.weights: Transition(c.i, c.j, c.costs[c.weights]) for c in pair}
    for label, w, fname in (
        ("fig1", ORIGINAL, "fig1_original.png"),
        ("fig3_optimized", OPTIMIZED, "fig3_optimized.png"),
        ("fig3_fitted", fit.weights, "fig3_fitted.png"),
    ):
        d = cost_matrix(dance, weights=w)
        images[label] = {
            **write_matrix_png(
                d,
                [chosen[w.name]],
                figs / fname,
                fps=dance.fps,
                clip=dance.name,
                weights=w.name,
                nu=w.nu,
                raw=raw,
            ),
            "weights": w.name,
            "optimum": _t(chosen[w.name]),
        }
    examples = instruction_examples(inp.walk, weights=OPTIMIZED, weight_sets=sets)
    clips: list[StimulusClip] = [*pair, *examples]
    manifest_path = write_stimulus_set(clips, sets, out_dir / "stimuli", sources=inp.sources)
    cut_images = {}
    for c in clips:
        if c.cut_frame is None:
            continue
        name = f"cut_{c.clip_id}.png"
        render_cut(
            c.motion,
            c.cut_frame,
            figs / name,
            before=3,
            after=3,
            step=2,
            title=f"{c.clip_id}: {c.source_a}[{c.i}] -> [{c.j}], cut at clip frame {c.cut_frame}",
        )
        cut_images[c.clip_id] = name
    step("stimuli")

    lstats = loo.stats()
    results: dict[str, Any] = {
        "format": "transition-study/reproduce",
        "version": 1,
        "created_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "code_version": code_version(),
        "input": {
            "description": inp.description,
            "directory": None if directory is None else str(directory),
            "fps": fps,
            "training_clips": {n: m.n_frames for n, m in mot.items()},
            "held_out": inp.held_out.name,
            "dance": dance.name,
            "walk": inp.walk.name,
        },
        "labels": {
            "n_candidates": len(cands),
            "n": len(labels),
            "n_bad": sum(t.bad for t in labels),
            "n_good": sum(not t.bad for t in labels),
            "rater": RATER_NAME,
            "synthetic": True,
            "file": "labels.csv",
        },
        "fit": _fit_json(fit),
        "fit_nu": {
            "best_nu": nufit.best_nu,
            "nus": nufit.nus.tolist(),
            "residuals": nufit.residuals.tolist(),
            "best": _fit_json(nufit.best),
        },
        "loo": {**lstats, "histogram": hist},
        "transfer": {
            "held_out": inp.held_out.name,
            "n": len(transfer.table),
            "identical": transfer.n_identical,
            "max_deviation": transfer.max_deviation,
            "reference": _t(transfer.reference),
        },
        "nu_sweep": {
            "motion": dance.name,
            "sweeps": sweeps,
            "unchanged": {k: all(r["deviation_frames"] == 0 for r in v) for k, v in sweeps.items()},
            "max_deviation": {k: max(r["deviation_frames"] for r in v) for k, v in sweeps.items()},
        },
        "images": images,
        "stimuli": {
            "manifest": str(manifest_path.relative_to(out_dir)),
            "clips": [
                {
                    "clip_id": c.clip_id,
                    "role": c.role,
                    "source": c.source_a,
                    "i": c.i,
                    "j": c.j,
                    "cut_frame": c.cut_frame,
                    "weights": c.weights,
                    "costs": dict(c.costs),
                    "n_frames": c.motion.n_frames,
                    "cut_image": cut_images.get(c.clip_id),
                }
                for c in clips
            ],
            "cut_frame": clip_cut_frame(fps),
        },
        "figures": {
            "loo_histogram": "loo_histogram.png",
            "transfer_histogram": "transfer_histogram.png",
            "nu_sweep": "nu_sweep.png",
        },
    }
    timings["total"] = round(time.perf_counter() - start, 3)
    results["timings_s"] = timings
    results = _clean(results)
    (out_dir / "results.json").write_text(
        json.dumps(results, indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    (out_dir / "report.html").write_text(render_html(results), encoding="utf-8")
    log.info("report: %s", out_dir / "report.html")
    return results


def render_html(results: Mapping[str, Any]) -> str:
    """The HTML report (figures referenced as ``figures/*.png`` beside it)."""
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("stimuli", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
    )
    return env.get_template("reproduce_report.html.j2").render(r=results)
