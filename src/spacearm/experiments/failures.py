"""What a reproduction could not judge: failed runs, figures and claims not made.

A run of the reproduction that fails (diverged, left its safe region, hit a
torque limit) gives no metrics, so the claims that read it are not evaluated
and the figures drawn from it show it only up to its failure.  That is not
"ok": :func:`collect` lists, per kind, the runs that failed (each with the
sample-time check's prediction when it made one), the figures that are
missing or drawn from a failed run, and the claims not evaluated;
``spacearm reproduce`` prints one line per kind on stderr, puts the same at
the top of the report and exits with 1.

The runs of the deliberate sample-time sweep are exempt: their failures are
the sweep's result; so are the runs repeated under another reading of NSMCTC
than the base one (listed apart, ``runs_under_other_readings``: a reading
that diverges is that reading's finding).  :func:`annotate_sweep` adds, to each of its rows, what
the sample-time check (:mod:`spacearm.simulation.sample_time`) predicts.
"""

from __future__ import annotations

from spacearm.experiments.runs import _controller, at_sample_time, sweep_specs
from spacearm.simulation import sample_time as st


def check_spec(scs: dict, spec):
    """The sample-time check of a run's controller, at the run's sample time."""
    sc = scs[spec.role]
    if spec.sample_time is not None:
        sc = at_sample_time(sc, spec.sample_time)
    return st.check_scenario(sc, spec.controller, _controller(sc, spec), spec.trajectory,
                             spec.t_final)


def annotate_sweep(scs: dict, sweep: list[dict]) -> None:
    """``predicted_stable`` (bool, None: no criterion) and ``check`` (a few
    words) on each row of the sample-time sweep."""
    specs = {(s.role, s.label, s.sample_time): s for s in sweep_specs(scs)}
    for row in sweep:
        spec = specs.get((row["scenario"], row["controller"], row["sample_time"]))
        res = check_spec(scs, spec) if spec is not None else None
        row["predicted_stable"] = None if res is None else res.stable
        row["check"] = "no criterion" if res is None else res.brief()


def collect(scs: dict, runs: dict, claims: list[dict], missing: list[tuple[str, str]],
            from_failed: dict[str, list[str]], untuned: str | None = None
            ) -> dict[str, list[str]]:
    """``runs``: each failed run (not of the sweep) with its message and the
    check's prediction; ``figures``: ``missing`` (file, why) and the figures
    drawn from a failed run (``from_failed``: file -> runs); ``claims``: the
    claims not evaluated, with why.  ``untuned``: without the tuning
    (``--no-cost``: no second process), the name of the tuned figure (lm_tuned.png),
    which, like what reads the tuned run, is then not asked for, so not
    missing."""
    from spacearm.experiments.claims import TUNED_LABEL

    if untuned is not None:
        missing = [(name, why) for name, why in missing if name != untuned]
        claims = [c for c in claims if TUNED_LABEL not in str(c.get("ours", ""))]
    failed, under_readings = [], []
    for ex in runs.values():
        s = ex.spec
        if s.measure == "sweep" or ex.metrics.get("success", True):
            continue
        why = st.predicted(ex.metrics.get("message", "failed"), check_spec(scs, s))
        # a run repeated under another reading of NSMCTC that fails is that
        # reading's result (its verdicts say so), as the sweep's failures are
        (under_readings if getattr(s, "reading", "") else failed).append(
            f"{s.role} {s.trajectory} {ex.label}: {why}")
    figures = [f"{name} (not made: {why})" for name, why in missing]
    figures += [f"{name} (drawn from the failed run{'s' if len(r) > 1 else ''} "
                f"{', '.join(r)})" for name, r in sorted(from_failed.items())]
    not_made = [f"{c['key']} ({c['ours'][len('not evaluated: '):]})" for c in claims
                if str(c.get("ours", "")).startswith("not evaluated")]
    return {"runs": failed, "figures": figures, "claims": not_made,
            "runs_under_other_readings": under_readings}


def lines(found: dict[str, list[str]]) -> list[str]:
    """One line per kind (none when nothing failed)."""
    out = []
    if found.get("runs"):
        out.append(f"{len(found['runs'])} run(s) failed: " + "; ".join(found["runs"]))
    if found.get("figures"):
        out.append(f"{len(found['figures'])} figure(s) could not be made whole: "
                   + "; ".join(found["figures"]))
    if found.get("claims"):
        out.append(f"{len(found['claims'])} claim(s) could not be judged: "
                   + "; ".join(found["claims"]))
    return out


__all__ = ["annotate_sweep", "check_spec", "collect", "lines"]
