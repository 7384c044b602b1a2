"""1-D beam mesh with an optional flap-hinge node (thesis Fig. 2-2).

Each node carries a displacement w and a slope w'.  The hinge node carries one shared displacement
and two slopes: w'_b, the outboard-end slope of element i-1, and w'_a, the inboard-end slope of
element i.  The hinge angle is (eq. 2.27)::

    beta = w'_a(i) - w'_b(i-1)

Global DOF order, node by node: w, w' (hinge node: w, w'_b, w'_a).  Boundary conditions remove DOFs
afterwards (:class:`Constraints`), so assembly never needs to know about them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Mesh", "Constraints", "mesh_segments"]


@dataclass(frozen=True)
class Mesh:
    """Nodes, element connectivity and the DOF map.

    Attributes
    ----------
    nodes : array (n_nodes,)
        Node stations [m], strictly increasing.
    hinge_node : int or None
        Index of the hinge node (must be interior), or None for a continuous beam.
    """

    nodes: np.ndarray
    hinge_node: int | None = None

    def __post_init__(self):
        nodes = np.asarray(self.nodes, dtype=float)
        object.__setattr__(self, "nodes", nodes)
        if nodes.ndim != 1 or len(nodes) < 2:
            raise ValueError(f"a mesh needs at least 2 nodes, got {nodes.shape}")
        if np.any(np.diff(nodes) <= 0):
            raise ValueError("mesh nodes must be strictly increasing")
        if self.hinge_node is not None and not 0 < self.hinge_node < len(nodes) - 1:
            raise ValueError(f"hinge_node must be interior (1..{len(nodes) - 2}), got {self.hinge_node}")

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_elements(self) -> int:
        return len(self.nodes) - 1

    @property
    def lengths(self) -> np.ndarray:
        """Element lengths [m], shape (n_el,)."""
        return np.diff(self.nodes)

    @property
    def n_dof(self) -> int:
        """Number of DOFs before boundary conditions."""
        return 2 * self.n_nodes + (1 if self.hinge_node is not None else 0)

    def w_dof(self, node: int) -> int:
        """Global index of the displacement DOF of ``node``."""
        h = self.hinge_node
        return 2 * node + (1 if h is not None and node > h else 0)

    def slope_dof(self, node: int, side: str = "out") -> int:
        """Global index of the slope DOF at ``node``.

        ``side`` matters only at the hinge: "in" is w'_b (end of the inboard element), "out" is w'_a.
        """
        base = self.w_dof(node) + 1
        if node == self.hinge_node and side == "out":
            return base + 1
        return base

    @property
    def element_dofs(self) -> np.ndarray:
        """Global DOFs of each element [w_a, w'_a, w_b, w'_b], int array (n_el, 4)."""
        rows = []
        for k in range(self.n_elements):
            rows.append([self.w_dof(k), self.slope_dof(k, "out"), self.w_dof(k + 1), self.slope_dof(k + 1, "in")])
        return np.asarray(rows, dtype=int)

    def locate(self, x: float) -> tuple[int, float]:
        """Element index and local coordinate xi in [0, 1] of station ``x`` [m]."""
        x = float(x)
        if not self.nodes[0] - 1e-12 <= x <= self.nodes[-1] + 1e-12:
            raise ValueError(f"station x = {x!r} m is outside the mesh [{self.nodes[0]:g}, {self.nodes[-1]:g}] m")
        # (Python's min and max on the scalars: np.clip's values, at a twentieth of its cost)
        k = min(max(int(np.searchsorted(self.nodes, x, side="right")) - 1, 0), self.n_elements - 1)
        xi = float((x - self.nodes[k]) / (self.nodes[k + 1] - self.nodes[k]))
        return k, min(max(xi, 0.0), 1.0)


def mesh_segments(breakpoints, n_elements: int) -> np.ndarray:
    """Nodes for exactly ``n_elements`` elements with a node on every breakpoint.

    Each segment between breakpoints gets a share of elements proportional to its length (at
    least one), so element sizes are as even as the breakpoints allow.

    Parameters
    ----------
    breakpoints : array (n_b,)
        Strictly increasing stations [m], first and last are the mesh ends.
    n_elements : int
        Total number of elements, >= number of segments.
    """
    bp = np.unique(np.asarray(breakpoints, dtype=float))
    seg = np.diff(bp)
    n_seg = len(seg)
    if int(n_elements) != n_elements or n_elements < n_seg:
        raise ValueError(
            f"n_elements must be an integer >= {n_seg} (one per segment between breakpoints "
            f"{np.round(bp, 6).tolist()}), got {n_elements!r}"
        )
    n_elements = int(n_elements)
    share = seg / seg.sum() * n_elements
    counts = np.maximum(1, np.floor(share).astype(int))
    # distribute the remainder to the segments with the largest element size
    while counts.sum() < n_elements:
        counts[np.argmax(seg / counts)] += 1
    while counts.sum() > n_elements:
        cand = np.where(counts > 1, seg / counts, np.inf)
        counts[np.argmin(cand)] -= 1
    pieces = [np.linspace(bp[i], bp[i + 1], counts[i] + 1)[:-1] for i in range(n_seg)]
    return np.concatenate(pieces + [bp[-1:]])


@dataclass(frozen=True)
class Constraints:
    """Fixed DOFs (homogeneous) and the map between full and reduced vectors."""

    n_dof: int
    fixed: tuple

    @property
    def free(self) -> np.ndarray:
        """Indices of the free DOFs in the full vector, int array (n_free,)."""
        mask = np.ones(self.n_dof, dtype=bool)
        mask[list(self.fixed)] = False
        return np.flatnonzero(mask)

    def reduce_matrix(self, A: np.ndarray) -> np.ndarray:
        f = self.free
        return A[np.ix_(f, f)]

    def reduce_vector(self, v: np.ndarray) -> np.ndarray:
        return v[..., self.free]

    def expand(self, v: np.ndarray) -> np.ndarray:
        """Full vector(s) from reduced ones, zeros on fixed DOFs; shape (..., n_dof)."""
        v = np.asarray(v)
        out = np.zeros(v.shape[:-1] + (self.n_dof,), dtype=v.dtype)
        out[..., self.free] = v
        return out
