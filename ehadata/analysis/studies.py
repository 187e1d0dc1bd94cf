"""Datasets and diagnoser sets for the studies in ``analysis/*.ipynb``.

A study reads the dataset of a campaign file. :func:`campaign_dataset` returns it, generating it
once: at full size ``<directory>/<campaign stem>.h5``; with ``runs=n`` a reduced copy of the
campaign (only ``runs`` and ``runs_per_task`` differ: same classes, sweeps, splits, seed and run
durations) into ``<directory>/<campaign stem>-<n>runs.h5``. :func:`study_runs` reads the size
from the environment variable ``EHADATA_STUDY_RUNS`` (unset: full size), so that the tests run
every notebook on small campaigns and a user runs them on the full ones.
:func:`evaluate_applicable` evaluates every diagnoser of a list that applies to the dataset and
says why the others do not.
"""

from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path

from ehadata.errors import ConfigError, NotApplicableError, bad_value

#: Environment variable of the reduced size (runs per campaign) of every study.
RUNS_VARIABLE = "EHADATA_STUDY_RUNS"
#: Environment variable of a comma-separated diagnoser list that replaces a study's own.
DIAGNOSERS_VARIABLE = "EHADATA_DIAGNOSERS"


def study_runs() -> int | None:
    """Runs per campaign from ``EHADATA_STUDY_RUNS``; None (full size) when unset or empty."""
    text = os.environ.get(RUNS_VARIABLE, "").strip()
    if not text:
        return None
    if not text.isdigit() or int(text) < 2:
        raise bad_value(RUNS_VARIABLE, "an integer >= 2 (runs per campaign), or unset for full size", text)
    return int(text)


def study_diagnosers(default) -> list[str]:
    """The diagnosers of ``EHADATA_DIAGNOSERS`` (comma-separated) if set, else ``default``."""
    text = os.environ.get(DIAGNOSERS_VARIABLE, "").strip()
    return [n.strip() for n in text.split(",") if n.strip()] if text else list(default)


def reduced_campaign_text(text: str, runs: int) -> str:
    """The campaign TOML ``text`` with ``runs`` runs in one task; everything else unchanged."""
    doc = tomllib.loads(text)
    if "campaign" not in doc or "runs" not in doc["campaign"]:
        raise ConfigError("the campaign file has no [campaign] runs")
    lines, section = [], ""
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            section = stripped
        elif section == "[campaign]" and stripped.split("=")[0].strip() in ("runs", "runs_per_task"):
            continue
        lines.append(line)
        if stripped == "[campaign]":
            lines += [f"runs = {runs}", f"runs_per_task = {runs}"]
    return "\n".join(lines) + "\n"


def campaign_dataset(campaign, *, runs: int | None = None, directory="datasets", workers: int | None = None,
                     stream=None) -> Path:
    """The dataset of the campaign file ``campaign``, generated if it does not exist yet.

    Parameters
    ----------
    campaign : str or Path
        A campaign TOML file (``generators/*.toml``).
    runs : int, optional
        Generate a reduced copy with this many runs (:func:`reduced_campaign_text`); None: the
        campaign as it is.
    directory : str or Path, default "datasets"
    workers : int, optional
        Worker processes for the generation (None: as many as the CPUs allow).
    stream : file, optional
        Where the generator's progress goes (default stderr).

    Returns
    -------
    Path
        The complete dataset file. An interrupted generation is resumed.
    """
    from ehadata.campaign import campaign_from_text
    from ehadata.dataset import generate

    source = Path(campaign)
    text = source.read_text(encoding="utf-8")
    if runs is not None:
        text = reduced_campaign_text(text, runs)
    out = Path(directory) / (f"{source.stem}.h5" if runs is None else f"{source.stem}-{runs}runs.h5")
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        generate(campaign_from_text(text, source=str(source)), out, workers=workers, resume=True,
                 stream=stream if stream is not None else sys.stderr)
    return out


def evaluate_applicable(runs, names, **kwargs) -> tuple[dict, dict]:
    """Evaluate every diagnoser of ``names`` that applies to ``runs``.

    Returns
    -------
    evaluations : dict of str to Evaluation
        Of :func:`ehadata.analysis.evaluate` (``kwargs`` passed on), in the order of ``names``.
    skipped : dict of str to str
        The diagnosers that do not apply (their one-line reason).
    """
    from ehadata.analysis.evaluation import evaluate

    evaluations, skipped = {}, {}
    for name in names:
        try:
            evaluations[name] = evaluate(runs, name, **kwargs)
        except (NotApplicableError, ConfigError) as exc:
            skipped[name] = str(exc).splitlines()[0]
    return evaluations, skipped
