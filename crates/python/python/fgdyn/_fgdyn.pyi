"""Type stubs of the extension module ``fgdyn._fgdyn`` (re-exported by ``fgdyn``)."""

import os
from typing import Any, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
PathLike = Union[str, "os.PathLike[str]"]
Ordering = Union[None, str, Sequence[str]]
Problem = Literal["inverse", "forward", "hybrid"]
Method = Literal["graph", "classic"]
PictureKind = Literal["graph", "matrix", "filled", "dag", "tree"]
#: ``{link: [fx, fy, fz, mx, my, mz]}`` (force first, about the link origin in link axes), or
#: ``{link: (wrench, "world")}`` about the world origin in world axes; (6,) or (B, 6) each.
#: ``{"link": "FL_FOOT", "type": "point" | "6d", "frame": "link" | "world"}`` (frame optional).
Contact = Mapping[str, str]
ExternalWrenches = Mapping[str, Union[ArrayLike, Tuple[ArrayLike, Literal["link", "world"]]]]

class ModelError(ValueError):
    """A robot or loop description file could not be read (names file, element, problem)."""

class SolveError(ValueError):
    """A state could not be solved (a batch names the failing state's index)."""

class Robot:
    """A robot model (URDF or SDFormat) and its dynamics.

    Every vector is in the order of ``joint_names``. Arrays are float64 of shape ``(n,)`` (one
    state) or ``(B, n)`` (a batch); results have the same shape. Picklable and thread-safe.
    """

    @staticmethod
    def from_file(
        path: PathLike, floating_base: bool = False, loops: Optional[PathLike] = None
    ) -> "Robot":
        """Loads a URDF or SDFormat file (``loops``: a JSON loop description)."""
    @property
    def name(self) -> str: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def loop_joint_names(self) -> List[str]: ...
    @property
    def nq(self) -> int: ...
    @property
    def nv(self) -> int: ...
    def info(self) -> Dict[str, Any]:
        """The model as ``fgdyn info --json`` prints it."""
    def inverse(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        *,
        gravity: Optional[ArrayLike] = None,
        external_wrenches: Optional[ExternalWrenches] = None,
        method: Method = "graph",
        ordering: Ordering = None,
        out: Optional[FloatArray] = None,
    ) -> FloatArray:
        """Inverse dynamics: tau from q, qd, qdd."""
    def forward(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        tau: ArrayLike,
        *,
        gravity: Optional[ArrayLike] = None,
        external_wrenches: Optional[ExternalWrenches] = None,
        method: Method = "graph",
        ordering: Ordering = None,
        out: Optional[FloatArray] = None,
    ) -> FloatArray:
        """Forward dynamics: qdd from q, qd, tau."""
    def hybrid(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        tau: ArrayLike,
        qdd_known: ArrayLike,
        *,
        gravity: Optional[ArrayLike] = None,
        external_wrenches: Optional[ExternalWrenches] = None,
        method: Method = "graph",
        ordering: Ordering = None,
        out: Optional[Tuple[FloatArray, FloatArray]] = None,
    ) -> Tuple[FloatArray, FloatArray]:
        """Hybrid dynamics: qdd given where qdd_known, tau elsewhere; returns (qdd, tau)."""
    def inverse_derivatives(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        *,
        gravity: Optional[ArrayLike] = None,
        external_wrenches: Optional[ExternalWrenches] = None,
        ordering: Ordering = None,
        out: Optional[Tuple[FloatArray, FloatArray, FloatArray]] = None,
    ) -> Tuple[FloatArray, FloatArray, FloatArray]:
        """(dtau_dq, dtau_dqd, M), each (nv, nv) or (B, nv, nv) (pin.computeRNEADerivatives).

        out: three float64 arrays of that shape, written and returned."""
    def forward_derivatives(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        tau: ArrayLike,
        *,
        gravity: Optional[ArrayLike] = None,
        external_wrenches: Optional[ExternalWrenches] = None,
        ordering: Ordering = None,
        out: Optional[Tuple[FloatArray, FloatArray, FloatArray]] = None,
    ) -> Tuple[FloatArray, FloatArray, FloatArray]:
        """(dqdd_dq, dqdd_dqd, Minv), each (nv, nv) or (B, nv, nv) (pin.computeABADerivatives).

        out: three float64 arrays of that shape, written and returned."""
    def hybrid_derivatives(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        tau: ArrayLike,
        qdd_known: ArrayLike,
        *,
        gravity: Optional[ArrayLike] = None,
        external_wrenches: Optional[ExternalWrenches] = None,
        ordering: Ordering = None,
        out: Optional[Tuple[FloatArray, FloatArray, FloatArray]] = None,
    ) -> Tuple[FloatArray, FloatArray, FloatArray]:
        """(d_solved_d_q, d_solved_d_qd, d_solved_d_known) of hybrid(q, qd, qdd, tau, qdd_known).

        out: three float64 arrays of that shape, written and returned."""
    def forward_contacts(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        tau: ArrayLike,
        contacts: Union[str, Sequence[Contact]],
        *,
        gravity: Optional[ArrayLike] = None,
        method: Method = "graph",
        ordering: Optional[str] = None,
    ) -> Tuple[FloatArray, List[FloatArray]]:
        """Forward dynamics with rigid contacts (the KKT system): (qdd, contact wrenches).

        One state (n,) or a batch (B, n): qdd of the same shape, one wrench array per contact
        ((3,) / (6,), or (B, 3) / (B, 6) for a batch)."""
    def inverse_contacts(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        contacts: Union[str, Sequence[Contact]],
        *,
        gravity: Optional[ArrayLike] = None,
        method: Method = "graph",
        ordering: Optional[str] = None,
    ) -> Tuple[FloatArray, List[FloatArray]]:
        """Inverse dynamics with rigid contacts (minimum-norm wrenches): (tau, wrenches).

        Shapes as forward_contacts."""
    def plan(
        self,
        problem: Problem = "inverse",
        ordering: Ordering = None,
        known_qdd: Optional[ArrayLike] = None,
    ) -> "Plan":
        """The symbolic elimination of a problem under an ordering."""
    def explain(
        self,
        path: PathLike,
        problem: Problem = "inverse",
        ordering: Ordering = None,
        known_qdd: Optional[ArrayLike] = None,
    ) -> None:
        """Writes the self-contained HTML report of ``fgdyn explain`` to ``path``."""

class Plan:
    """One symbolic elimination: Bayes net, Bayes tree, cost, pictures, numeric solves."""

    @property
    def problem(self) -> str: ...
    @property
    def known_qdd(self) -> BoolArray: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def ordering_name(self) -> str: ...
    @property
    def ordering(self) -> List[str]: ...
    @property
    def flops(self) -> int: ...
    @property
    def width(self) -> int: ...
    @property
    def fill_in(self) -> int: ...
    @property
    def conditionals(self) -> List[Dict[str, Any]]: ...
    @property
    def cliques(self) -> List[Dict[str, Any]]: ...
    @property
    def compiled(self) -> bool: ...
    def solve(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: Optional[ArrayLike] = None,
        tau: Optional[ArrayLike] = None,
        *,
        gravity: Optional[ArrayLike] = None,
        external_wrenches: Optional[ExternalWrenches] = None,
    ) -> Any:
        """tau (inverse), qdd (forward) or (qdd, tau) (hybrid)."""
    def svg(self, kind: PictureKind = "dag") -> str: ...
    def dot(self, kind: PictureKind = "dag") -> str: ...
    def algorithm(self) -> str: ...
    def _repr_svg_(self) -> str: ...
