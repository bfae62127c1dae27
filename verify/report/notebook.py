"""Building blocks of the cells of the derivation report (``dsclab report``).

The report's notebook (``verify/report/derivation.py``, a jupytext script) shows
each step of the paper as a statement, a derivation with dsclab's own functions,
the derived expression and the verdict of its check.  The objects here are what
its code cells display.  Each one carries a MIME bundle:

- :class:`Equation`: ``text/latex`` (``$$ lhs = latex(expr) $$``; Jupyter shows it
  with MathJax, :func:`~dsclab.verify.report.html_page.render_html` turns it into
  MathML) and ``text/plain``;
- :class:`CheckCard`: the check's result as JSON (:data:`CHECK_MIME`, what the
  HTML renderer reads), an HTML card (for Jupyter) and plain text;
- :class:`CheckTable`: the table of every check shown so far (:data:`TABLE_MIME`);
- :class:`Picture`: a matplotlib figure as PNG, with alt text;
- :class:`Note` (Markdown) and :class:`Text` (preformatted).

:func:`display` shows them in a Jupyter kernel and prints their plain text
elsewhere, so the notebook script also runs as a plain Python program.

Examples
--------
>>> import sympy as sp
>>> x = sp.Symbol('x')
>>> Equation(r'\\dot{y}', sp.sin(x)**2)._repr_mimebundle_()[0]['text/latex']
'$$\\\\dot{y} = \\\\sin^{2}{\\\\left(x \\\\right)}$$'
>>> latex(sp.Symbol('x2fdot1')), latex(sp.Symbol('ahat3_dot'))
('\\\\dot{x}_{2f1}', '\\\\dot{\\\\hat{a}}_{3}')
"""

from __future__ import annotations

import base64
import importlib.util
import io
import math
import sys
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import sympy as sp

from ..studies.formula_tex import latex, latex_name
from .cards import (
    CHECK_MIME,
    TABLE_MIME,
    VERDICT_ORDER,
    VERDICT_STYLE,
    CheckCard,
    CheckTable,
    check_card_html,
    check_table_html,
    record_differences,
    verdict_badge,
)

#: Re-exported from :mod:`dsclab.verify.report.cards`, where the check cards live.
__all__ = [
    "CHECK_MIME", "TABLE_MIME", "VERDICT_STYLE", "VERDICT_ORDER", "latex", "latex_name",
    "Equation", "Note", "Text", "Picture", "CheckCard", "CheckTable", "CheckLog", "display",
    "show", "feature", "check_card_html", "check_table_html", "verdict_badge", "check_record",
    "record_differences",
    "tracking_table", "needs_duration", "comparison_note",
]



# --------------------------------------------------------------------------------------
# displayable objects
# --------------------------------------------------------------------------------------

def _in_kernel() -> bool:
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    try:
        ip = shell.get_ipython()
    except AttributeError:  # pragma: no cover - an unusual IPython
        return False
    return ip is not None and getattr(ip, "kernel", None) is not None


def display(*objs: Any) -> None:
    """Show ``objs``: rich output in a Jupyter kernel, their plain text otherwise.

    Examples
    --------
    >>> display(Text('S11 rms 0.02 m'))
    S11 rms 0.02 m
    """
    if _in_kernel():
        from IPython.display import display as ipy_display
        ipy_display(*objs)
        return
    for obj in objs:
        bundle = obj._repr_mimebundle_() if hasattr(obj, "_repr_mimebundle_") else None
        data = bundle[0] if isinstance(bundle, tuple) else bundle
        print(data.get("text/plain", repr(obj)) if data else repr(obj))


@dataclass(frozen=True)
class Equation:
    """``lhs relation expr`` as display math, e.g. ``Equation(r'\\bar{x}_3', eq21_xbar3())``.

    Parameters
    ----------
    lhs
        LaTeX of the left-hand side.
    expr
        A SymPy expression (or matrix), or a LaTeX string when ``raw``.
    relation
        LaTeX of the relation (``=``, ``\\le``, ``:=``).
    raw
        ``expr`` is already LaTeX.

    Examples
    --------
    >>> Equation('a', 'b', raw=True)._repr_mimebundle_()[0]['text/plain']
    'a = b'
    """

    lhs: str
    expr: Any
    relation: str = "="
    raw: bool = False

    @property
    def tex(self) -> str:
        """The LaTeX of the whole equation (without ``$$``)."""
        rhs = self.expr if self.raw else latex(self.expr)
        return f"{self.lhs} {self.relation} {rhs}" if self.lhs else rhs

    def _repr_mimebundle_(self, include=None, exclude=None):
        plain = self.expr if self.raw else sp.sstr(self.expr, full_prec=False)
        plain = f"{self.lhs} {self.relation} {plain}" if self.lhs else str(plain)
        return {"text/latex": f"$${self.tex}$$", "text/plain": plain}, {}


def show(lhs: str, expr: Any, *, relation: str = "=", raw: bool = False) -> None:
    """Display ``lhs relation expr`` (an :class:`Equation`).

    Returns None, so a cell that ends with ``show(...)`` displays the equation once.

    Examples
    --------
    >>> show('z', sp.Integer(2))
    z = 2
    """
    display(Equation(lhs, expr, relation=relation, raw=raw))


@dataclass(frozen=True)
class Note:
    """A sentence or paragraph of Markdown (may contain ``$...$`` math).

    Examples
    --------
    >>> Note('*no* sensitivity study')._repr_mimebundle_()[0]['text/markdown']
    '*no* sensitivity study'
    """

    markdown: str

    def _repr_mimebundle_(self, include=None, exclude=None):
        return {"text/markdown": self.markdown, "text/plain": self.markdown}, {}


@dataclass(frozen=True)
class Text:
    """Preformatted text (a table printed by dsclab), with an optional title.

    Examples
    --------
    >>> Text('a  b', title='t')._repr_mimebundle_()[0]['text/plain']
    't\\na  b'
    """

    text: str
    title: str = ""

    def _repr_mimebundle_(self, include=None, exclude=None):
        plain = f"{self.title}\n{self.text}" if self.title else self.text
        return {"text/plain": plain}, {}


@dataclass
class Picture:
    """A matplotlib figure as an embedded PNG, with alt text (figures are closed after use).

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> from matplotlib.backends.backend_agg import FigureCanvasAgg
    >>> fig = Figure(figsize=(1, 1)); _ = FigureCanvasAgg(fig)
    >>> data, meta = Picture(fig, alt='empty')._repr_mimebundle_()
    >>> base64.b64decode(data['image/png'])[:4], meta['image/png']['alt']
    (b'\\x89PNG', 'empty')
    """

    figure: Any
    alt: str
    dpi: int = 100
    _png: str | None = field(default=None, repr=False)

    def png(self) -> str:
        """The figure as base64 PNG text (rendered once)."""
        if self._png is None:
            buf = io.BytesIO()
            self.figure.savefig(buf, format="png", dpi=self.dpi)
            self._png = base64.b64encode(buf.getvalue()).decode("ascii")
        return self._png

    def _repr_mimebundle_(self, include=None, exclude=None):
        return ({"image/png": self.png(), "text/plain": f"[figure: {self.alt}]"},
                {"image/png": {"alt": self.alt}})


# --------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------

def _clean(value: Any) -> Any:
    """JSON-safe copy: non-finite floats become strings."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def check_record(result: Any) -> dict:
    """The JSON-ready record of a check result (a ``CheckResult`` or its ``to_dict()``).

    A ``CheckResult`` with a ``condition_expr`` or ``corrected_expr`` adds its LaTeX
    (:func:`latex`, the paper's names) as ``condition_latex``, ``corrected_latex``,
    which the cards show as math (:mod:`dsclab.verify.report.cards`).

    Examples
    --------
    >>> check_record({'id': 'x', 'verdict': 'holds', 'counterexample': {'a': float('nan')}})
    {'id': 'x', 'verdict': 'holds', 'counterexample': {'a': 'nan'}}
    >>> from dsclab.symbolic.checking import CheckResult, Verdict
    >>> r = CheckResult('x', 'c', 'm', Verdict.HOLDS_IF, None, 'e', condition='x2f1 > 0 always',
    ...                 condition_expr=sp.Symbol('x2f1') > 0)
    >>> check_record(r)['condition_latex']
    'x_{2f1} > 0'
    """
    data = result.to_dict() if hasattr(result, "to_dict") else dict(result)
    for key in ("condition", "corrected"):
        expr = getattr(result, f"{key}_expr", None)
        cached = getattr(result, f"{key}_latex", None)   # a result read from the check cache
        if cached is not None:
            data[f"{key}_latex"] = cached
        elif expr is not None:
            data[f"{key}_latex"] = latex(expr)
    return _clean(data)



class CheckLog:
    """Runs the checks of ``dsclab check`` step by step and remembers what it showed.

    :meth:`run` runs the named checks (as ``dsclab check --only`` does) and
    displays one :class:`CheckCard` each; :meth:`remaining` names the
    registered checks not run yet; :meth:`table` displays all results.

    Examples
    --------
    >>> log = CheckLog()
    >>> log.run('eq6')  # doctest: +ELLIPSIS
    eq6: holds — (6) ẋ1 = J(x1) x2, ...
    >>> list(log.records), 'eq6' in log.remaining()
    (['eq6'], False)

    ``precomputed`` (check records, as :func:`check_record` makes them, or the
    path of a JSON list of them, e.g. what ``dsclab paper`` hands its report)
    are shown instead of running those checks again:

    >>> log = CheckLog(precomputed=[{'id': 'eq6', 'verdict': 'holds', 'claim': 'c'}])
    >>> log.run('eq6')
    eq6: holds — c
    """

    def __init__(self, *, precomputed: Sequence[Mapping] | str | None = None) -> None:
        self.records: dict[str, dict] = {}
        if isinstance(precomputed, str):
            import json
            from pathlib import Path
            precomputed = json.loads(Path(precomputed).read_text(encoding="utf-8"))
        self._given = {str(r["id"]): _clean(dict(r)) for r in precomputed or ()}

    def run(self, *ids: str) -> None:
        """Run the checks ``ids`` (in this order) and display their cards (see :attr:`records`)."""
        by_id = {cid: self._given[cid] for cid in ids if cid in self._given}
        todo = [cid for cid in ids if cid not in by_id]
        if todo:
            from ..studies.checks import run_checks
            report = run_checks(only=todo)
            by_id.update({r.id: check_record(r) for r in report.results})
        for cid in ids:
            self.records[cid] = by_id[cid]
            display(CheckCard(by_id[cid]))

    def remaining(self) -> list[str]:
        """Registered check ids (paper order) that :meth:`run` has not run."""
        from ..studies.checks import registry
        return [cid for cid in registry() if cid not in self.records]

    def table(self) -> None:
        """Display the table of every check run so far, in paper order."""
        from ..studies.checks import registry
        order = {cid: i for i, cid in enumerate(registry())}
        recs = sorted(self.records.values(), key=lambda r: order.get(r["id"], len(order)))
        display(CheckTable(recs))


def feature(module: str) -> bool:
    """Whether the dsclab feature implemented by ``module`` exists in this installation.

    Examples
    --------
    >>> feature('dsclab.verify.studies.complexity'), feature('dsclab.verify.no_such_feature')
    (True, False)
    """
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


# --------------------------------------------------------------------------------------
# Section IV: what a section needs from the run
# --------------------------------------------------------------------------------------

def needs_duration(what: str, *, needed: float, duration: float) -> Note | None:
    """A :class:`Note` saying that ``what`` needs a run longer than ``needed`` s, or ``None``.

    Examples
    --------
    >>> needs_duration('This table', needed=20.0, duration=5.0).markdown
    'This table needs a run longer than 20 s; the scenario runs 5 s.'
    >>> needs_duration('This table', needed=20.0, duration=20.001) is None
    True
    """
    if duration > needed:
        return None
    return Note(f"{what} needs a run longer than {needed:g} s; the scenario runs {duration:g} s.")


def tracking_table(runs: Sequence[tuple[str, Any]], *, duration: float,
                   t_settle: float = 20.0) -> Note | Text:
    """rms of S11, S12, S̄13 after ``t_settle`` and max |u| per run, as in Fig. 2(b)–(d).

    Parameters
    ----------
    runs
        (label, trace) pairs; a trace is a :class:`~dsclab.verify.sim.trace.Trace`
        (possibly the partial trace of a run that stopped).
    duration
        The scenario's horizon (s).
    t_settle
        Errors are measured from this time on (s).

    Returns
    -------
    Text or Note
        The table; a :class:`Note` saying what it needs when the scenario ends
        at or before ``t_settle``.  A run that stopped before ``t_settle`` gets
        a row saying where it stopped.

    Examples
    --------
    >>> tracking_table([], duration=5.0).markdown  # doctest: +ELLIPSIS
    'The table of tracking errors after t = 20 s needs a run longer than 20 s; ...'
    """
    short = needs_duration(f"The table of tracking errors after t = {t_settle:g} s",
                           needed=t_settle, duration=duration)
    if short is not None:
        return short
    rows = [f"  {'controller':<13} {'S11 rms/m':>10} {'S12 rms/m':>10} "
            f"{'S̄13 rms/rad':>12} {'max|u|/V':>10}"]
    for label, tr in runs:
        sm = tr.summary(t_settle=t_settle) if tr is not None and tr.n else None
        if sm is None or sm["S11"]["rms"] is None:
            end = f"{float(tr.t[-1]):g} s" if tr is not None and tr.n else "the start"
            rows.append(f"  {label:<13} stopped at {end}, before t = {t_settle:g} s")
            continue
        rows.append(f"  {label:<13} {sm['S11']['rms']:10.4f} {sm['S12']['rms']:10.4f} "
                    f"{sm['Sbar13']['rms']:12.4f} {sm['max_abs_u']:10.2f}")
    return Text("\n".join(rows), title=f"tracking errors after t = {t_settle:g} s")


def comparison_note(comparison: Any, *, what: str = "the simulation") -> Note | None:
    """A :class:`Note` naming the panels of a paper comparison that are flagged, or ``None``.

    ``comparison`` is a :class:`~dsclab.verify.studies.paper_data.Comparison`; a
    panel is flagged when its rms difference to the paper exceeds
    :data:`~dsclab.verify.studies.paper_data.FLAG_RATIO` times its reading
    uncertainty (:meth:`Comparison.flagged`, :meth:`Comparison.summary_line`).

    Examples
    --------
    >>> from dsclab.verify.studies.paper_data import Comparison, PanelDiff
    >>> c = Comparison(rows=[PanelDiff('a4_hat', 3, 0.5, 1.0, 0.2, 4.5, 't', 5.0, 0.1)])
    >>> print(comparison_note(c, what='the DSC run').markdown)  # doctest: +ELLIPSIS
    **Flagged, the DSC run:** 1 of 1 panel differs ... a4\\_hat 5x\\.
    >>> comparison_note(Comparison(rows=[PanelDiff('u1', 3, 0.1, 1.0, 0.2, 4.5, 't', 5.0, 0.1)]))
    """
    if not comparison.flagged():
        return None
    from ...design.usertext import md_text
    return Note(f"**Flagged, {md_text(what)}:** {md_text(comparison.summary_line())}")
