"""The study outputs of ``dsclab paper`` in the derivation report: figures and their tables.

When the main job builds the report, the report's directory already holds what
the studies wrote (:data:`STUDY_FIGURES`: ``fig2.png`` … ``remark5.png``,
``sweep/plots/*.png``, ``fit/*.png``, and the ``.txt`` tables beside them).  The notebook asks a
:class:`StudyOutputs` for them section by section; each figure is handed out once
(:meth:`StudyOutputs.figure`), so it is embedded exactly once, as PNG data (the
page stays self-contained).  :meth:`StudyOutputs.leftover` hands out any other
PNG of the directory, and :meth:`StudyOutputs.missing_note` says in one line which
study figures are not included and which command makes them.

A directory whose ``noise/summary.json`` names another scenario is not used
(its figures would not be this report's).

Examples
--------
>>> outs = StudyOutputs(None, scenario='paper')
>>> outs.figure('fig2.png') is None, outs.usable
(True, False)
>>> print(outs.missing_note().markdown)  # doctest: +ELLIPSIS
Study figures not included (no `dsclab paper` outputs here): remark5\\.png, ...; `dsclab paper --out DIR` writes them with this report.
"""

from __future__ import annotations

import base64
import fnmatch
import json
from dataclasses import dataclass
from pathlib import Path

from ...design.usertext import md_text
from .notebook import Note, Text

__all__ = ["StudyFigure", "STUDY_FIGURES", "FilePicture", "StudyOutputs", "FILE_KEY",
           "PNG_SIGNATURE"]

#: Key of an embedded file's name in the ``image/png`` output metadata.
FILE_KEY = "dsclab_file"
#: The first bytes of every PNG file.
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class StudyFigure:
    """A figure ``dsclab paper`` writes: where, which section of the report shows it, caption.

    ``pattern`` is a path relative to the directory (``fnmatch`` wildcards allowed);
    ``drawn_here``: the report draws its own version when the file is absent;
    ``paper_task``: written only for a scenario that tracks the paper's reference
    (its absence is explained in its section, not listed as missing).
    """

    pattern: str
    section: str
    caption: str
    drawn_here: bool = False
    paper_task: bool = False


#: The study figures of ``dsclab paper``, in the order the report shows them.
STUDY_FIGURES: tuple[StudyFigure, ...] = (
    StudyFigure("fig2.png", "simulation", "Fig. 2 (dsclab paper): trajectory and tracking "
                "errors S11, S12, S13; the run with disturbance solid, without dashed, "
                "backstepping dash-dot, the paper digitized as markers", True),
    StudyFigure("fig3.png", "simulation", "Fig. 3 (dsclab paper): control inputs u1, u2 and "
                "estimates â1 to â4; the run with disturbance solid, without dashed, the "
                "paper digitized as markers", True),
    StudyFigure("complexity.png", "remark3", "Remark 3 (dsclab paper): operations, CasADi "
                "instructions and time per call of DSC and backstepping, level by level", True),
    StudyFigure("adaptation.png", "remark6", "Remark 6 (dsclab paper): estimates and tracking "
                "error over 600 s for σ-modification, e-modification and projection", True),
    StudyFigure("remark5.png", "remark5", "Remark 5 by simulation (dsclab paper): the "
                "tracking error as each gain is swept alone"),
    StudyFigure("filters.png", "analysis", "The linearization (dsclab paper, dsclab analyze): "
                "closed-loop poles, and the DSC filters against the loop"),
    StudyFigure("sweep/plots/*.png", "sweep", "The one-at-a-time gain sweep (dsclab paper): "
                "every metric as each gain alone goes from 1/2 to 2 times its value"),
    StudyFigure("tornado.png", "sensitivity", "Local sensitivity (dsclab paper): d ln J / d ln p "
                "of every metric to every gain"),
    StudyFigure("guarantee.png", "theorem1", "Theorem 1 in numbers (dsclab paper, dsclab "
                "guarantee): V(t) against the levels of the theorem, and V̇(t) against the "
                "bound −2ζ(V − V_p) + ε of (39) along the run"),
    StudyFigure("tune/convergence.png", "tune", "A tuned design (dsclab paper, dsclab tune): the "
                "objective per iteration"),
    StudyFigure("tune/before_after.png", "tune", "A tuned design (dsclab paper, dsclab tune): "
                "the paper's gains and the tuned ones on the scenario's own seed"),
    StudyFigure("fit/fit_fig2.png", "fit", "What the paper did not print (dsclab paper, "
                "dsclab fit): Fig. 2 with the stated constants (grey), the inferred ones of "
                "paper-fitted (red, in figure time) and the paper digitized (dots)",
                paper_task=True),
    StudyFigure("fit/fit_fig3.png", "fit", "What the paper did not print (dsclab paper, "
                "dsclab fit): Fig. 3 with the stated constants (grey), the inferred ones of "
                "paper-fitted (red, in figure time) and the paper digitized (dots)",
                paper_task=True),
    StudyFigure("examples/figure8/fig2.png", "realism", "Your path (dsclab paper): the shipped "
                "figure-8 (lemniscate) with the paper's robot, gains and disturbance"),
    StudyFigure("examples/figure8/drive.png", "realism", "Your path (dsclab paper): the "
                "figure-8's voltages, currents, wheel velocities and position error"),
    StudyFigure("examples/waypoints/fig2.png", "realism", "Your path (dsclab paper): the shipped "
                "slalom through waypoints (quintic spline), waypoints marked"),
    StudyFigure("antiwindup/antiwindup.png", "realism", "Your motors (dsclab paper, dsclab "
                "antiwindup): the paper's run at u_max = 12 V and 24 V, adaptation running "
                "or frozen while clamped"),
    StudyFigure("sample-rate/sample_rate.png", "realism", "Your controller rate (dsclab paper, "
                "dsclab sample-rate): rms position error against the sample time, relative to "
                "the continuous-time controller"),
)


@dataclass(frozen=True)
class FilePicture:
    """A PNG file of the directory as an embedded image (its bytes as base64), with alt text.

    Examples
    --------
    >>> data, meta = FilePicture('fig2.png', PNG_SIGNATURE, 'Fig. 2')._repr_mimebundle_()
    >>> data['image/png'], meta['image/png'][FILE_KEY]
    ('iVBORw0KGgo=', 'fig2.png')
    """

    name: str
    data: bytes
    alt: str

    def _repr_mimebundle_(self, include=None, exclude=None):
        return ({"image/png": base64.b64encode(self.data).decode("ascii"),
                 "text/plain": f"[figure: {self.alt}]"},
                {"image/png": {"alt": self.alt, FILE_KEY: self.name}})


class StudyOutputs:
    """The study outputs found in ``directory`` for the scenario named ``scenario``.

    Parameters
    ----------
    directory
        The report's output directory (``None``: no directory, nothing is found).
    scenario
        The report's scenario name; a directory whose ``noise/summary.json``
        names another one is not used (:attr:`reason` says so).
    """

    def __init__(self, directory: str | Path | None, *, scenario: str):
        self.directory = None if directory is None else Path(directory)
        self.scenario = scenario
        self.reason = ""
        self._shown: set[str] = set()
        if self.directory is None or not self.directory.is_dir():
            self.reason = "no `dsclab paper` outputs here"
            return
        summary = self.directory / "noise" / "summary.json"
        try:
            other = json.loads(summary.read_text(encoding="utf-8")).get("scenario")
        except (OSError, ValueError, AttributeError):
            other = None
        if other is not None and str(other) != scenario:
            self.reason = (f"the `dsclab paper` outputs here are of the scenario "
                           f"{md_text(str(other))}, not of this report's")

    @property
    def usable(self) -> bool:
        """Whether the directory's outputs belong to this report."""
        return not self.reason

    def _png(self, rel: str) -> bytes | None:
        path = self.directory / rel
        try:
            data = path.read_bytes() if path.is_file() else None
        except OSError:
            return None
        return data if data and data.startswith(PNG_SIGNATURE) else None

    def _matches(self, pattern: str) -> list[str]:
        if not self.usable:
            return []
        if not any(c in pattern for c in "*?["):
            return [pattern] if self._png(pattern) is not None else []
        base = self.directory / Path(pattern).parent
        names = sorted(p.relative_to(self.directory).as_posix() for p in base.glob("*.png"))
        return [n for n in names if fnmatch.fnmatch(n, pattern) and self._png(n) is not None]

    def _take(self, rel: str, caption: str) -> FilePicture | None:
        if rel in self._shown:
            return None
        data = self._png(rel)
        if data is None:
            return None
        self._shown.add(rel)
        return FilePicture(rel, data, caption)

    def has(self, name: str) -> bool:
        """Whether the directory holds the PNG ``name`` and it has not been shown yet."""
        return self.usable and name not in self._shown and self._png(name) is not None

    def figure(self, name: str) -> FilePicture | None:
        """The figure ``name`` (a path of :data:`STUDY_FIGURES`), once; None when absent or shown."""
        if not self.usable:
            return None
        fig = next((f for f in STUDY_FIGURES if fnmatch.fnmatch(name, f.pattern)), None)
        caption = fig.caption if fig else name
        if fig and "*" in fig.pattern:
            caption = f"{caption} ({Path(name).stem})"
        return self._take(name, caption)

    def figures(self, section: str) -> list[FilePicture]:
        """Every not yet shown figure of ``section`` found in the directory."""
        out = []
        for fig in STUDY_FIGURES:
            if fig.section == section:
                out += [p for p in (self.figure(n) for n in self._matches(fig.pattern)) if p]
        return out

    def leftover(self) -> list[FilePicture]:
        """Every other PNG of the directory and of ``sweep/plots`` not shown yet."""
        if not self.usable:
            return []
        names = sorted({p.relative_to(self.directory).as_posix()
                        for d in (self.directory, self.directory / "sweep" / "plots")
                        for p in d.glob("*.png")})
        return [p for p in (self._take(n, f"{n} (dsclab paper)") for n in names) if p]

    def text(self, name: str) -> str | None:
        """The text file ``name`` of the directory (a study's table), or None."""
        if not self.usable:
            return None
        try:
            return (self.directory / name).read_text(encoding="utf-8").rstrip("\n")
        except (OSError, UnicodeDecodeError):
            return None

    def table(self, name: str) -> Text | None:
        """The text file ``name`` as a :class:`~dsclab.verify.report.notebook.Text` titled
        with its name, or None."""
        text = self.text(name)
        return None if text is None else Text(text, title=f"{name} of dsclab paper")

    def missing(self) -> list[str]:
        """The study figures the report cannot show (it draws none of its own for them).

        The paper-task figures (:attr:`StudyFigure.paper_task`) are not listed: their
        section says why they are absent.
        """
        return [f.pattern for f in STUDY_FIGURES
                if not f.drawn_here and not f.paper_task and not self._matches(f.pattern)]

    def missing_note(self) -> Note | None:
        """One line: which study figures are not included and which command makes them."""
        missing = self.missing()
        if not missing:
            return None
        why = self.reason or "not in this directory"
        return Note(f"Study figures not included ({why}): "
                    + ", ".join(md_text(m) for m in missing)
                    + "; `dsclab paper --out DIR` writes them with this report.")
