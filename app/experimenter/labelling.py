"""The motion library, labelling and fitting from the dashboard: BVH uploads (validated with
:func:`stimuli.load_bvh`), candidate transitions, labels per rater, Cohen's kappa, the
labelled-transitions CSV the fitting reads, and background jobs (propose, fit, LOO
cross-validation, a new stimulus set) whose state and progress live in the ``jobs`` table.

The motion library is imported inside the functions (it pulls numpy/pandas), so the web app
starts fast."""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
import re
import secrets
import tempfile
import threading
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from app.errors import InvalidResponseError, NotFoundError
from app.settings import Settings
from app.storage.models import Job, LibraryMotion, TransitionCandidate, TransitionLabel, utcnow

if TYPE_CHECKING:
    from stimuli.labels import LabelledTransition
    from stimuli.motion import Motion
    from stimuli.weights import WeightSet

logger = logging.getLogger(__name__)
LABELS: tuple[str, ...] = ("good", "bad", "skip")
JOB_KINDS: tuple[str, ...] = ("propose", "fit", "crossval", "stimuli")
LIBRARY_FPS = 30.0
PREVIEW_S = 1.5
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,119}$")
_cache_lock = threading.Lock()
_motion_cache: dict[tuple[str, str], Motion] = {}


def library_dir(settings: Settings) -> Path:
    """Where uploaded BVH files live."""
    return settings.data_dir / "library"


def _clean_name(filename: str) -> str:
    stem = Path(filename.replace("\\", "/")).name
    if stem.lower().endswith(".bvh"):
        stem = stem[:-4]
    if not _NAME_RE.match(stem):
        raise InvalidResponseError(
            f"file name {filename!r}: the clip name must be 1-120 letters, digits or _.- "
            "(starting with a letter or digit) followed by .bvh",
            slug="bad-file-name",
        )
    return stem


def add_motion(
    session: Session, settings: Settings, filename: str, blob: bytes, *, actor: str
) -> LibraryMotion:
    """Validate an uploaded BVH file and add it to the library (replacing a same-named one).

    A malformed file raises :class:`InvalidResponseError` carrying the parser's message
    (file name, line, expected vs found); nothing is stored then."""
    from stimuli import load_bvh, unmapped_joints
    from stimuli.errors import StimuliError

    name = _clean_name(filename)
    if not blob:
        raise InvalidResponseError(f"{filename}: the file is empty", slug="bad-bvh")
    with tempfile.TemporaryDirectory(prefix="ts-upload-") as tmp:
        path = Path(tmp) / f"{name}.bvh"
        path.write_bytes(blob)
        try:
            motion = load_bvh(path, name=name)
        except StimuliError as exc:
            message = str(exc).replace(str(path), f"{name}.bvh").replace(tmp + "/", "")
            raise InvalidResponseError(message, slug="bad-bvh") from exc
    directory = library_dir(settings)
    directory.mkdir(parents=True, exist_ok=True)
    file_name = f"{name}.bvh"
    (directory / file_name).write_bytes(blob)
    row = session.get(LibraryMotion, name) or LibraryMotion(name=name)
    row.file_name = file_name
    row.sha256 = hashlib.sha256(blob).hexdigest()
    row.n_frames = motion.n_frames
    row.fps = float(motion.fps)
    row.n_joints = motion.n_joints
    row.unmapped = unmapped_joints(motion.joint_names, motion.roles)
    row.uploaded_by = actor
    row.uploaded_at = utcnow()
    session.add(row)
    session.commit()
    return row


def library(session: Session) -> list[LibraryMotion]:
    """The library's motions by name."""
    return list(session.scalars(select(LibraryMotion).order_by(LibraryMotion.name)))


def load_motion(settings: Settings, row: LibraryMotion) -> Motion:
    """The motion of a library row at the library rate (cached by name and file hash)."""
    from stimuli import load_bvh, resample

    key = (row.name, row.sha256)
    with _cache_lock:
        cached = _motion_cache.get(key)
    if cached is not None:
        return cached
    motion = load_bvh(library_dir(settings) / row.file_name, name=row.name)
    if not math.isclose(motion.fps, LIBRARY_FPS, rel_tol=1e-9):
        motion = resample(motion, fps=LIBRARY_FPS)
    with _cache_lock:
        _motion_cache[key] = motion
    return motion


def motions(session: Session, settings: Settings) -> dict[str, Motion]:
    """Every library motion by name (30 fps)."""
    return {row.name: load_motion(settings, row) for row in library(session)}


# ---------------------------------------------------------------- candidates and labels


def add_candidates(session: Session, found: Sequence[tuple[str, int, str, int, str]]) -> int:
    """Store new candidates ``(clip_a, i, clip_b, j, reason)``; returns how many were new."""
    existing: set[tuple[str, int, str, int]] = {
        (a, i, b, j)
        for a, i, b, j in session.execute(
            select(
                TransitionCandidate.clip_a,
                TransitionCandidate.frame_i,
                TransitionCandidate.clip_b,
                TransitionCandidate.frame_j,
            )
        ).all()
    }
    added = 0
    for a, i, b, j, reason in found:
        if (a, i, b, j) in existing:
            continue
        existing.add((a, i, b, j))
        session.add(
            TransitionCandidate(clip_a=a, frame_i=i, clip_b=b, frame_j=j, reason=reason[:32])
        )
        added += 1
    session.commit()
    return added


def candidate(session: Session, candidate_id: int) -> TransitionCandidate:
    """One candidate, or :class:`NotFoundError`."""
    row = session.get(TransitionCandidate, candidate_id)
    if row is None:
        raise NotFoundError(f"there is no candidate {candidate_id}", slug="unknown-candidate")
    return row


def next_candidate(session: Session, rater: str) -> TransitionCandidate | None:
    """The first candidate ``rater`` has not labelled yet (in proposal order)."""
    done = select(TransitionLabel.candidate_id).where(TransitionLabel.rater == rater)
    return session.scalars(
        select(TransitionCandidate)
        .where(TransitionCandidate.id.not_in(done))
        .order_by(TransitionCandidate.id)
        .limit(1)
    ).first()


def save_label(
    session: Session, candidate_id: int, rater: str, label: str, note: str = ""
) -> TransitionLabel:
    """Store (or replace) ``rater``'s label of a candidate."""
    if label not in LABELS:
        raise InvalidResponseError(
            f"label must be one of {', '.join(LABELS)}, got {label!r}",
            errors=[{"field": "label", "message": "not good/bad/skip", "given": label}],
        )
    candidate(session, candidate_id)
    row = session.scalars(
        select(TransitionLabel).where(
            TransitionLabel.candidate_id == candidate_id, TransitionLabel.rater == rater
        )
    ).first() or TransitionLabel(candidate_id=candidate_id, rater=rater)
    row.label = label
    row.note = note.strip()[:1000]
    row.labelled_at = utcnow()
    session.add(row)
    session.commit()
    return row


def progress(session: Session) -> dict[str, Any]:
    """Candidates, and labels per rater and kind."""
    per: dict[str, dict[str, int]] = {}
    for rater, label, n in session.execute(
        select(TransitionLabel.rater, TransitionLabel.label, func.count()).group_by(
            TransitionLabel.rater, TransitionLabel.label
        )
    ).all():
        per.setdefault(rater, dict.fromkeys(LABELS, 0))[label] = int(n)
    total = int(session.scalar(select(func.count()).select_from(TransitionCandidate)) or 0)
    return {"candidates": total, "raters": per}


def cohen_kappa(a: Sequence[str], b: Sequence[str]) -> float:
    """Cohen's kappa of two raters' labels of the same items (NaN when chance agreement
    is total, e.g. both raters gave one and the same label to everything)."""
    if len(a) != len(b):
        raise ValueError(f"kappa needs paired labels; got {len(a)} and {len(b)}")
    n = len(a)
    if n == 0:
        return float("nan")
    cats = sorted(set(a) | set(b))
    p_o = sum(x == y for x, y in zip(a, b, strict=True)) / n
    p_e = sum((a.count(c) / n) * (b.count(c) / n) for c in cats)
    if p_e >= 1.0:
        return float("nan")
    return (p_o - p_e) / (1.0 - p_e)


def agreement(session: Session) -> list[dict[str, Any]]:
    """Cohen's kappa for every pair of raters over the candidates both labelled good/bad."""
    by_rater: dict[str, dict[int, str]] = {}
    for row in session.scalars(select(TransitionLabel).where(TransitionLabel.label != "skip")):
        by_rater.setdefault(row.rater, {})[row.candidate_id] = row.label
    out = []
    for r1, r2 in itertools.combinations(sorted(by_rater), 2):
        shared = sorted(set(by_rater[r1]) & set(by_rater[r2]))
        a = [by_rater[r1][c] for c in shared]
        b = [by_rater[r2][c] for c in shared]
        kappa = cohen_kappa(a, b)
        out.append(
            {
                "raters": [r1, r2],
                "n": len(shared),
                "agree": sum(x == y for x, y in zip(a, b, strict=True)),
                "kappa": None if math.isnan(kappa) else round(kappa, 4),
            }
        )
    return out


def labelled_transitions(session: Session, rater: str | None = None) -> list[LabelledTransition]:
    """The good/bad labels (skips left out) as the fitting's records, one per rater."""
    from stimuli.labels import LabelledTransition

    query = (
        select(TransitionLabel, TransitionCandidate)
        .join(TransitionCandidate, TransitionCandidate.id == TransitionLabel.candidate_id)
        .where(TransitionLabel.label != "skip")
        .order_by(TransitionCandidate.id, TransitionLabel.rater)
    )
    if rater is not None:
        query = query.where(TransitionLabel.rater == rater)
    return [
        LabelledTransition(
            clip_a=c.clip_a,
            i=c.frame_i,
            clip_b=c.clip_b,
            j=c.frame_j,
            label="bad" if lab.label == "bad" else "good",
            rater=lab.rater,
            note=lab.note,
        )
        for lab, c in session.execute(query).all()
    ]


def labels_csv(session: Session, rater: str | None = None) -> str:
    """The labelled-transitions CSV (:func:`stimuli.labels.format_labels`)."""
    from stimuli.labels import format_labels

    return format_labels(labelled_transitions(session, rater))


def candidate_clip(
    session: Session, settings: Settings, cand: TransitionCandidate
) -> dict[str, Any]:
    """Player JSON of a candidate: up to 1.5 s before the cut and 1.5 s from it."""
    from stimuli import make_clip, player_clip

    rows = {r.name: r for r in library(session) if r.name in (cand.clip_a, cand.clip_b)}
    if cand.clip_a not in rows or cand.clip_b not in rows:
        raise NotFoundError(
            f"candidate {cand.id} refers to a clip missing from the library", slug="unknown-clip"
        )
    a = load_motion(settings, rows[cand.clip_a])
    b = load_motion(settings, rows[cand.clip_b])
    before = min(PREVIEW_S, cand.frame_i / a.fps)
    after = min(PREVIEW_S, (b.n_frames - cand.frame_j) / b.fps)
    clip = make_clip(a, cand.frame_i, b, cand.frame_j, before_s=before, after_s=after)
    return player_clip(clip, clip_id=f"candidate-{cand.id}")


# ---------------------------------------------------------------- jobs


def start_job(
    factory: sessionmaker[Session],
    settings: Settings,
    kind: str,
    params: Mapping[str, Any],
    *,
    actor: str,
    background: bool = True,
) -> Job:
    """Record a job and run it in a thread (or inline when ``background`` is false)."""
    if kind not in JOB_KINDS:
        raise InvalidResponseError(f"job kind must be one of {JOB_KINDS}, got {kind!r}")
    with factory() as session:
        job = Job(
            id="j_" + secrets.token_hex(6),
            kind=kind,
            status="queued",
            params=dict(params),
            done=0,
            total=0,
            message="queued",
            created_by=actor,
        )
        session.add(job)
        session.commit()
    if background:
        threading.Thread(
            target=run_job, args=(factory, settings, job.id), daemon=True, name=job.id
        ).start()
    else:
        run_job(factory, settings, job.id)
    return job


def jobs(session: Session, *, limit: int = 30) -> list[Job]:
    """The newest jobs."""
    return list(session.scalars(select(Job).order_by(Job.created_at.desc()).limit(limit)))


def job(session: Session, job_id: str) -> Job:
    """One job, or :class:`NotFoundError`."""
    row = session.get(Job, job_id)
    if row is None:
        raise NotFoundError(f"there is no job {job_id!r}", slug="unknown-job")
    return row


def job_json(row: Job) -> dict[str, Any]:
    """A job's state for the progress poller."""
    return {
        "id": row.id,
        "kind": row.kind,
        "status": row.status,
        "done": row.done,
        "total": row.total,
        "message": row.message,
        "result": row.result,
    }


Reporter = Callable[[int, int, str], None]


def _reporter(factory: sessionmaker[Session], job_id: str) -> Reporter:
    def report(done: int, total: int, message: str) -> None:
        with factory() as session:
            row = session.get(Job, job_id)
            if row is not None:
                row.done, row.total, row.message = done, total, message[:500]
                session.commit()

    return report


def run_job(factory: sessionmaker[Session], settings: Settings, job_id: str) -> None:
    """Run a recorded job to the end, storing progress, the result or the error."""
    report = _reporter(factory, job_id)
    with factory() as session:
        row = job(session, job_id)
        row.status, row.message = "running", "starting"
        session.commit()
        kind, params = row.kind, dict(row.params)
    try:
        with factory() as session:
            runner = _RUNNERS[kind]
            result = runner(session, settings, params, report, job_id)
        status, message = "done", "finished"
    except Exception as exc:  # a job's failure is shown on its page, never raised
        logger.exception("job %s (%s) failed", job_id, kind)
        status, message = "failed", _job_error(exc)
        result = None
    with factory() as session:
        row = job(session, job_id)
        row.status, row.message, row.result, row.finished_at = status, message, result, utcnow()
        session.commit()


def _job_error(exc: Exception) -> str:
    from stimuli.errors import StimuliError

    if isinstance(exc, StimuliError | InvalidResponseError | NotFoundError):
        return str(exc)
    return f"internal error ({type(exc).__name__}); see the server log"


def _labels_and_motions(
    session: Session, settings: Settings, params: Mapping[str, Any]
) -> tuple[list[LabelledTransition], dict[str, Motion]]:
    from stimuli.errors import StimuliError

    labels = labelled_transitions(session, params.get("rater") or None)
    if not labels:
        raise StimuliError("there are no good/bad labels yet; label some candidates first")
    library_motions = motions(session, settings)
    session.commit()  # end the read transaction: SQLite writers (progress) must not wait
    return labels, {n: m for n, m in library_motions.items() if n in _clips(labels)}


def _clips(labels: Sequence[LabelledTransition]) -> set[str]:
    return {c for t in labels for c in (t.clip_a, t.clip_b)}


def _run_propose(
    session: Session, settings: Settings, params: Mapping[str, Any], report: Reporter, _id: str
) -> dict[str, Any]:
    from stimuli.errors import StimuliError
    from stimuli.proposals import propose_candidates

    library_motions = motions(session, settings)
    session.commit()  # end the read transaction before the long computation
    if not library_motions:
        raise StimuliError("the motion library is empty; upload BVH files first")
    found = propose_candidates(
        library_motions,
        per_pair=int(params.get("per_pair", 3)),
        seed=int(params.get("seed", 0)),
        progress=lambda d, t: report(d, t, f"clip pair {d} of {t}"),
    )
    added = add_candidates(session, [(c.clip_a, c.i, c.clip_b, c.j, c.reason) for c in found])
    return {"proposed": len(found), "added": added}


def _weights_json(w: WeightSet) -> dict[str, Any]:
    return json.loads(json.dumps(w.to_dict(), default=str))  # type: ignore[no-any-return]


def _run_fit(
    session: Session, settings: Settings, params: Mapping[str, Any], report: Reporter, job_id: str
) -> dict[str, Any]:
    from stimuli.fitting import fit_weights

    labels, library_motions = _labels_and_motions(session, settings, params)
    report(0, 1, f"fitting {len(labels)} labels")
    fit = fit_weights(
        labels, library_motions, nu=float(params.get("nu", 1.0)), name=f"fitted-{job_id}"
    )
    report(1, 1, "fitted")
    return {
        "weights": _weights_json(fit.weights),
        "residual": fit.residual,
        "zeroed": list(fit.zeroed),
        "auc": fit.auc,
        "auc_original": fit.auc_original,
        "n_labels": len(labels),
        "summary": fit.summary(),
    }


def _run_crossval(
    session: Session, settings: Settings, params: Mapping[str, Any], report: Reporter, _id: str
) -> dict[str, Any]:
    from stimuli.crossval import leave_one_out

    labels, library_motions = _labels_and_motions(session, settings, params)
    loo = leave_one_out(
        labels,
        library_motions,
        nu=float(params.get("nu", 1.0)),
        progress=lambda d, t: report(d, t, f"refit {d} of {t}"),
    )
    stats = {k: (None if math.isnan(v) else v) for k, v in loo.stats().items()}
    table = json.loads(loo.table.to_json(orient="records"))
    return {"stats": stats, "table": table[:500], "weights": _weights_json(loo.full.weights)}


def _run_stimuli(
    session: Session, settings: Settings, params: Mapping[str, Any], report: Reporter, job_id: str
) -> dict[str, Any]:
    from stimuli import ORIGINAL, WeightSet, cost_matrix, cost_matrix_image
    from stimuli.errors import StimuliError
    from stimuli.search import Transition
    from stimuli.stimulus_pairs import stimulus_pair, write_stimulus_set

    fit_job = job(session, str(params.get("fit_job", "")))
    if fit_job.kind not in ("fit", "crossval") or fit_job.result is None:
        raise StimuliError(f"job {fit_job.id!r} has no fitted weights")
    fitted = WeightSet.from_dict(fit_job.result["weights"], source=f"job {fit_job.id}")
    rows = {r.name: r for r in library(session)}
    name_a, name_b = str(params.get("motion", "")), str(params.get("second_motion") or "")
    if name_a not in rows or (name_b and name_b not in rows):
        raise StimuliError(f"motion {name_a!r} / {name_b!r} is not in the library")
    a = load_motion(settings, rows[name_a])
    b = load_motion(settings, rows[name_b]) if name_b else None
    session.commit()  # end the read transaction before the long computation
    weight_sets = (ORIGINAL, fitted)
    report(0, 3, "searching the optimal transitions")
    clips = stimulus_pair(a, b, weight_sets=weight_sets)
    out_dir = settings.data_dir / "stimulus_sets" / job_id
    sources = {name_a: library_dir(settings) / rows[name_a].file_name}
    if name_b:
        sources[name_b] = library_dir(settings) / rows[name_b].file_name
    manifest_path = write_stimulus_set(clips, weight_sets, out_dir, sources=sources)
    report(1, 3, "cost matrix images")
    marks = [Transition(c.i, c.j, float(c.costs[c.weights])) for c in clips]
    images = {}
    for k, w in enumerate(weight_sets):
        d = cost_matrix(a, b, weights=w, nu=w.nu)
        png, lo, hi = cost_matrix_image(d, marks=marks)
        (out_dir / f"cost-{k}.png").write_bytes(png)
        images[w.name] = {"file": f"cost-{k}.png", "min": lo, "max": hi}
        report(2 + k, 3, f"cost matrix {w.name}")
    return {
        "manifest": json.loads(manifest_path.read_text(encoding="utf-8")),
        "transitions": [
            {"weights": c.weights, "i": c.i, "j": c.j, "costs": dict(c.costs)} for c in clips
        ],
        "images": images,
        "clips": [c.clip_id for c in clips],
    }


_RUNNERS: dict[
    str, Callable[[Session, Settings, Mapping[str, Any], Reporter, str], dict[str, Any]]
] = {
    "propose": _run_propose,
    "fit": _run_fit,
    "crossval": _run_crossval,
    "stimuli": _run_stimuli,
}


def stimulus_set_file(settings: Settings, job_id: str, file_name: str) -> Path:
    """A file of a generated stimulus set (only plain names inside its folder)."""
    if not re.match(r"^[A-Za-z0-9_.-]{1,120}$", file_name) or file_name.startswith("."):
        raise NotFoundError(f"there is no file {file_name!r}", slug="unknown-file")
    path = settings.data_dir / "stimulus_sets" / job_id / file_name
    if not re.match(r"^j_[0-9a-f]{12}$", job_id) or not path.is_file():
        raise NotFoundError(f"job {job_id!r} has no file {file_name!r}", slug="unknown-file")
    return path
