"""The design NLP's layout: where each block of its variables w and constraints g sits.

The decision vector is ``w = [x, z, v]``: the trajectory's coefficients, the lifted node
states (none in task space) and the criterion's slack variables. The constraints are
``g = [vech(G/s − matrix(v)), rows(v), z − B x, limit rows]``: the criterion residual, the
slack's own rows (criterion A), the lift, then one block per limit whose rows are constraints
(limits on lifted node states are bounds on z instead). Everything before the limit rows is an
equality. One :class:`Layout` is built per problem (:meth:`Layout.build`) and handed to whoever
indexes w, g or their multipliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class Layout:
    """Sizes, and from them slices, of every block of the NLP's w and g (see the module doc).

    Attributes:
        n_x: trajectory coefficients; n_z: lifted node states (0 in task space);
        n_slack: criterion slack variables v;
        n_tri: entries of vech of the criterion's matrix, (n + n_ν)(n + n_ν + 1)/2;
        n_slack_rows: the slack's own equalities ``rows(v) = 0``;
        limit_rows: (name, rows) of each limit block that is constraint rows, in g's order.
    """

    n_x: int
    n_z: int
    n_slack: int
    n_tri: int
    n_slack_rows: int
    limit_rows: tuple[tuple[str, int], ...] = ()

    @classmethod
    def build(cls, n_x: int, n_z: int, slack, limit_blocks) -> Layout:
        """The layout of a problem with a :class:`oed.design.objective.CriterionSlack` and the
        limit blocks (:class:`oed.design.limits.LimitBlock`) that are constraint rows."""
        return cls(n_x=n_x, n_z=n_z, n_slack=int(slack.variables.numel()), n_tri=slack.n_tri,
                   n_slack_rows=int(slack.rows.numel()),
                   limit_rows=tuple((b.name, b.rows.stop - b.rows.start) for b in limit_blocks))

    def variables(self, x, z, slack):
        """w = [x, z, v] (CasADi), each block checked against its size."""
        return self._stack((x, self.n_x), (z, self.n_z), (slack, self.n_slack))

    def constraints(self, residual, slack_rows, lift, limit_rows):
        """g = [residual, slack rows, lift, limit rows] (CasADi, dense), each block checked
        against its size."""
        return ca.densify(self._stack((residual, self.n_tri), (slack_rows, self.n_slack_rows),
                                      (lift, self.n_z), (limit_rows, self.n_g - self.n_equalities)))

    @staticmethod
    def _stack(*blocks):
        for expression, size in blocks:
            if int(expression.numel()) != size:
                raise ValueError(f"an NLP block has {int(expression.numel())} entries where its "
                                 f"layout has {size}")
        return ca.vertcat(*(expression for expression, _ in blocks))

    # --- w ---------------------------------------------------------------------------------

    @property
    def x(self) -> slice:
        return slice(0, self.n_x)

    @property
    def z(self) -> slice:
        return slice(self.n_x, self.n_x + self.n_z)

    @property
    def slack(self) -> slice:
        return slice(self.n_x + self.n_z, self.n_w)

    @property
    def n_w(self) -> int:
        return self.n_x + self.n_z + self.n_slack

    # --- g ---------------------------------------------------------------------------------

    @property
    def residual(self) -> slice:
        """vech(G/s − matrix(v)): one row per entry of the criterion's matrix (their multipliers μ)."""
        return slice(0, self.n_tri)

    @property
    def slack_rows(self) -> slice:
        return slice(self.n_tri, self.n_residual)

    @property
    def lift(self) -> slice:
        return slice(self.n_residual, self.n_equalities)

    @property
    def limits(self) -> slice:
        return slice(self.n_equalities, self.n_g)

    def limit(self, name: str) -> slice:
        """The rows of g of one limit block (its name in :attr:`limit_rows`)."""
        start = self.n_equalities
        for block, count in self.limit_rows:
            if block == name:
                return slice(start, start + count)
            start += count
        raise KeyError(f"no limit rows named {name!r}; the NLP has {[b for b, _ in self.limit_rows]}")

    @property
    def n_residual(self) -> int:
        """The criterion residual and the slack rows."""
        return self.n_tri + self.n_slack_rows

    @property
    def n_equalities(self) -> int:
        """The rows with zero bounds: the criterion residual, the slack rows and the lift."""
        return self.n_residual + self.n_z

    @property
    def n_g(self) -> int:
        return self.n_equalities + sum(count for _, count in self.limit_rows)
