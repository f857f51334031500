"""Which equations determine the output: structural matching and reachability.

A component model carries equations its output does not depend on: MSL's
``SpringDamper`` computes ``lossPower = f_d*v_rel`` (a product, for a heat
port), ``Integrator`` sets a Boolean ``local_reset``. They must not make a
linear servo "nonlinear". :func:`relevant_rows` finds the equations that do
determine the output: match every scalar equation to one unknown it contains
(a maximum bipartite matching; a state and its derivative count as one
unknown, as in the balance count of a Modelica tool), then follow, from the
output, the unknowns each matched equation contains. The equations reached
form a square subsystem that references no other unknown, so they determine
the output alone; the others (and their unknowns) can be left out without
changing the input-output map.
"""

from __future__ import annotations

__all__ = ["relevant_rows", "maximum_matching"]


def maximum_matching(rows: list[frozenset[int]], n_cols: int) -> list[int | None]:
    """For each row, the column it is matched to (or None), maximising the number matched.

    Kuhn's augmenting paths, iterative (no recursion limit on large models).
    """
    match_col: dict[int, int] = {}          # column -> row
    match_row: list[int | None] = [None] * len(rows)
    adjacency = [sorted(r) for r in rows]
    for start in range(len(rows)):
        # DFS from `start` over alternating paths
        parent: dict[int, tuple[int, int | None]] = {}   # column -> (row that reached it, previous column)
        stack = [(start, None)]
        seen_rows = {start}
        found = None
        while stack and found is None:
            row, via = stack.pop()
            for col in adjacency[row]:
                if col in parent:
                    continue
                parent[col] = (row, via)
                owner = match_col.get(col)
                if owner is None:
                    found = col
                    break
                if owner not in seen_rows:
                    seen_rows.add(owner)
                    stack.append((owner, col))
        if found is None:
            continue
        col = found
        while col is not None:      # flip the path
            row, prev = parent[col]
            match_col[col] = row
            match_row[row] = col
            col = prev
    return match_row


def relevant_rows(rows: list[frozenset[int]], n_cols: int, outputs: set[int]) -> set[int] | None:
    """Indices of the rows that determine the unknowns `outputs`, or None without a complete matching.

    Parameters
    ----------
    rows : list of frozenset of int
        For each scalar equation, the unknowns (column indices, 0..n_cols-1) it contains.
    n_cols : int
        Number of unknowns.
    outputs : set of int
        The unknowns whose values are wanted.
    """
    if len(rows) != n_cols:
        return None
    match_row = maximum_matching(rows, n_cols)
    if any(m is None for m in match_row):
        return None
    row_of = {col: r for r, col in enumerate(match_row)}
    reached = set(outputs)
    stack = list(outputs)
    keep: set[int] = set()
    while stack:
        col = stack.pop()
        r = row_of[col]
        if r in keep:
            continue
        keep.add(r)
        for other in rows[r]:
            if other not in reached:
                reached.add(other)
                stack.append(other)
    return keep
