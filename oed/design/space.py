"""What the design problem needs of a design space: the interface :class:`JointSpace` and
:class:`TaskSpace` share (:class:`DesignSpace`). Declarations only."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

if TYPE_CHECKING:
    import casadi as ca
    import numpy as np

    from oed.design.layout import Layout
    from oed.design.limits import Limit, LimitBlock, LimitRows
    from oed.design.objective import CriterionSlack
    from oed.spec import Spec


@runtime_checkable
class DesignSpace(Protocol):
    """The NLP pieces of one spec's design space, built once (symbolic construction).

    Attributes:
        spec: the validated spec.
        excitation: the parameterisation; ``x = vec(C)``, C (n_basis, n_channels).
        robot: the :class:`oed.model.robot.RobotModel` (joint space) or None (task space).
        proxy: the collision proxy's rows or None (task space, ``collision.constrain`` off).
        limit_table: the limits this kind of space can keep (:mod:`oed.design.limits`).
        n_x: size of the decision vector x; x: the decision vector (MX); z: the lifted node
            states (MX, empty in task space); lift: ``z = lift @ x`` (constant).
        G: the Gramian (n, n) at the nodes, an expression of x and z.
        limits: the limit rows at the nodes.
        barrier, expand, solver_options: how Ipopt is best run on this space's NLP.
    """

    spec: Spec
    excitation: Any
    robot: Any
    proxy: Any
    limit_table: ClassVar[tuple[Limit, ...]]
    n_x: int
    x: ca.MX
    z: ca.MX
    lift: ca.DM
    G: ca.MX
    limits: LimitRows
    barrier: ClassVar[str]
    expand: ClassVar[bool]
    solver_options: ClassVar[dict]

    def coefficient_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of x (n_x,) each."""
        ...

    def derivatives(self, slack: CriterionSlack, parameter: ca.MX, g: ca.MX, layout: Layout,
                    constraint_blocks: list[tuple[LimitBlock, ca.MX]], hessian: bool,
                    entry_factor: ca.MX | None = None) -> dict:
        """Ipopt's ``jac_g`` / ``hess_lag`` options the space assembles itself ({} for CasADi's own)."""
        ...
