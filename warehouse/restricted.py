"""Evaluate the views for a few scenario-runs without expanding them over the whole store.

DuckDB does not push a `run_id` / `scenario_id` filter down through the candidate-grain views (the
window over `av_mode_distances`, the cross join with `settings`, the `union all` of the arms), so
`select ... from candidate_costs where run_id = ... and scenario_id = ...` expands every candidate x
mode x setting of the store first (2.2 s and 1.3 GB on the demo warehouse, linear in its size). Here
every view a query reads, transitively, becomes a CTE of its own file's text, and every run fact
those texts read a CTE of the same name holding only the wanted keys, so DuckDB reads only those
rows. The view texts are the same, so the rows are the same as long as a row keyed by (run,
scenario) depends only on that scenario-run's facts and on dimensions: the assumption the marts
rest on too (`warehouse.marts`), which `warehouse.marts.check_sql` (`sql/queries/check_mart.sql`) verifies.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

from warehouse.catalogue import RUN_FACTS
from warehouse.migrations import VIEW_ORDER, view_texts

# The keys of one scenario-run, as the queries that read one route name their bind parameters.
ONE_SCENARIO_RUN = "run_id = $run_id and scenario_id = $scenario_id"

_LINE_COMMENT = re.compile(r"--[^\n]*")
_WORD = re.compile(r"[a-z_][a-z0-9_]*")
_LEADING_WITH = re.compile(r"^(?:\s*--[^\n]*\n)*\s*with\s", re.IGNORECASE)


def sql_words(text: str) -> set[str]:
    """The lower-case words of `text` outside `--` comments (relation names among them)."""
    return set(_WORD.findall(_LINE_COMMENT.sub(" ", text).lower()))


def view_reads(texts: Mapping[str, str]) -> dict[str, set[str]]:
    """View -> the other views its text names."""
    return {name: (sql_words(text) & set(texts)) - {name} for name, text in texts.items()}


def view_closure(roots: Iterable[str], reads: Mapping[str, set[str]], stop: Iterable[str] = ()) -> list[str]:
    """`roots` and every view they read, transitively, not descending into `stop`; in view order."""
    stop = set(stop)
    seen: set[str] = set()
    pending = list(roots)
    while pending:
        name = pending.pop()
        if name in seen:
            continue
        seen.add(name)
        if name not in stop:
            pending.extend(reads[name])
    return [name for name in VIEW_ORDER if name in seen]


def restricted_ctes(
    text: str,
    keys: str,
    texts: Mapping[str, str] | None = None,
    substitutes: Mapping[str, str] | None = None,
) -> list[str]:
    """CTEs that shadow every view `text` reads (transitively) and every run fact they read.

    Each run fact becomes `select * from main.<fact> where <keys>`, each view its own text, and a
    view of `substitutes` the SQL given for it (its text is not descended into: a mart read instead).
    In dependency order, so they can head one `with` list before `text`'s own CTEs.
    """
    texts = view_texts() if texts is None else texts
    substitutes = substitutes or {}
    read = sql_words(text)
    views = view_closure(read & set(texts), view_reads(texts), stop=substitutes)
    used = read.union(*(sql_words(texts[name]) for name in views if name not in substitutes))
    ctes = [f"{table} as (select * from main.{table} where {keys})" for table in RUN_FACTS if table in used]
    for name in views:
        ctes.append(
            f"{name} as ({substitutes[name]})" if name in substitutes else f"{name} as (\n{texts[name]}\n)"
        )
    return ctes


def restrict_query(text: str, keys: str = ONE_SCENARIO_RUN, texts: Mapping[str, str] | None = None) -> str:
    """`text` (a query over views and facts) evaluated over the rows of `keys` only.

    `keys` is a condition on the run facts' columns with the query's own bind parameters (default:
    `$run_id` and `$scenario_id`); the query must itself keep only rows of those keys, or it would
    silently lose the others. Its own `with` list follows the shadowing CTEs.
    """
    ctes = restricted_ctes(text, keys, texts)
    if not ctes:
        return text
    head = "with " + ",\n".join(ctes)
    match = _LEADING_WITH.match(text)
    if match:
        return f"{head},\n{text[match.end() :]}"
    return f"{head}\n{text}"
