"""A stand-in for CasADi that builds no graph: the values-only pass of a plant's builders.

The plant builders (:func:`~compliantctl.verify.engine.dynamics.dynamics_with_parts`, the
projection and the program of :mod:`compliantctl.verify.engine.compiled_run`) register every
plant value with a :class:`~compliantctl.verify.engine.dynamics.ParameterPack` while they build
the CasADi expressions. A sweep run needs only the values (the compiled step is reused), so
the same builders run a second way: with a values-only pack whose ``ca`` is :data:`NO_GRAPH`.
Every symbolic operation then returns one inert :class:`Placeholder` (no allocation, no
graph), while the numbers handed to the pack are computed by the same lines of code as in
the symbolic pass, so the values vector is the same bit for bit (one registration order,
one implementation).
"""

from __future__ import annotations

from typing import Any

__all__ = ["Placeholder", "PLACEHOLDER", "NO_GRAPH", "algebra"]


class Placeholder:
    """An expression that is never evaluated: every operation on it gives itself.

    Arithmetic, comparisons, indexing, calls, attribute access (``.T``) and iteration over
    a placeholder all return the placeholder; it is never truthy so that an ``if`` on an
    expression in the builders is a bug that shows (it raises).
    """

    __slots__ = ()

    def _same(self, *_args: Any, **_kwargs: Any) -> "Placeholder":
        return self

    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = _same
    __truediv__ = __rtruediv__ = __pow__ = __rpow__ = __neg__ = __pos__ = _same
    __matmul__ = __rmatmul__ = __lt__ = __le__ = __gt__ = __ge__ = _same
    __getitem__ = __call__ = _same

    def __eq__(self, other: Any) -> "Placeholder":  # type: ignore[override]
        return self

    def __ne__(self, other: Any) -> "Placeholder":  # type: ignore[override]
        return self

    __hash__ = object.__hash__

    def __getattr__(self, name: str) -> "Placeholder":
        return self

    def __bool__(self) -> bool:
        raise TypeError("a values-only plant build branched on a symbolic expression; "
                        "branch on plant values only")


_PLACEHOLDER = Placeholder()
#: The one placeholder every operation gives (a values-only builder may return it directly).
PLACEHOLDER = _PLACEHOLDER


class _NoGraph:
    """The CasADi names the builders use, each returning the placeholder (``casadi`` itself is never imported)."""

    def __getattr__(self, name: str) -> Any:
        return _PLACEHOLDER


#: Use as ``ca`` in a values-only pass: ``NO_GRAPH.SX.sym("x", 3)``, ``NO_GRAPH.mtimes(a, b)`` … give a placeholder.
NO_GRAPH = _NoGraph()


def algebra(expression: Any) -> Any:
    """The algebra ``expression`` belongs to: :data:`NO_GRAPH` for a placeholder, else ``casadi``.

    Parameters
    ----------
    expression : casadi.SX or Placeholder
        A symbol of the build under way (a state vector, say).

    Returns
    -------
    module or _NoGraph
        ``casadi`` for a symbolic build, :data:`NO_GRAPH` for a values-only one.
    """
    if isinstance(expression, Placeholder):
        return NO_GRAPH
    import casadi as ca  # casadi (~90 ms to import): only when a plant is built symbolically (start-up time)
    return ca
