"""The compiled search of the point-cloud rows (``ccbf_manip_native.CloudSearch``).

The bounds of :meth:`.cloud.CloudPairs._search` (block bounds; the blocks' k-DOP; the voxels'
capsule, k-DOP and the geometry's own bounds; Coal), for all rows of one cloud in one C++ call
(native/cloud_search.cpp; docs/pointcloud.md), best first: one heap of blocks and voxels keyed by
their bound, each refined by one stage when it reaches the top, so only what lies below the
final distance is ever refined or queried. It runs in the cloud's frame: the voxel centres are
never transformed per step. The NumPy search stays the reference and the fallback: the class is
used only when the compiled module has it at this module's :data:`CLOUD_SEARCH_ABI`, and a term
checks its first results against the NumPy search (:meth:`.cloud.CloudPairs._search_compiled`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from . import coal_results
from .point_bounds import DIRECTIONS, hull_planes

__all__ = ["CLOUD_SEARCH_ABI", "CompiledSearch"]

#: the interface of ``ccbf_manip_native.CloudSearch`` this module calls
CLOUD_SEARCH_ABI = 1


def _pose(cloud: Any) -> np.ndarray:
    """(4, 4) world ← cloud, C-contiguous."""
    return np.ascontiguousarray(cloud.pose.homogeneous, dtype=float)


class CompiledSearch:
    """The rows' search in one compiled call per cloud (module doc).

    Args:
        geometry_model: The term's geometry model; its first ``len(geometries)`` objects are the rows' geometries.
        geometries: The Coal geometries of those objects.
        cap_a, cap_b, cap_r: Their bounding capsules (geometry frame).
        support: (G, len(DIRECTIONS)) k-DOP support values.
        slack, tie, max_queries, probes: As in :mod:`.cloud`.
    """

    def __init__(
        self,
        geometry_model: pin.GeometryModel,
        geometries: list[Any],
        *,
        cap_a: np.ndarray,
        cap_b: np.ndarray,
        cap_r: np.ndarray,
        support: np.ndarray,
        slack: float,
        tie: float,
        max_queries: int,
        probes: int,
    ) -> None:
        if not self.available():
            raise RuntimeError(f"ccbf_manip_native has no CloudSearch of interface {CLOUD_SEARCH_ABI}")
        hulls = [hull_planes(g) for g in geometries]
        spec = (
            np.ascontiguousarray(np.hstack((cap_a, cap_b)).reshape(-1, 6), dtype=float),
            np.ascontiguousarray(cap_r, dtype=float),
            np.ascontiguousarray(support, dtype=float).reshape(len(geometries), len(DIRECTIONS)),
            np.ascontiguousarray(DIRECTIONS, dtype=float),
            [p for p, _ in hulls],
            [v for _, v in hulls],
            float(slack),
            float(tie),
            int(max_queries),
            int(probes),
        )
        self._search = coal_results.compiled_attribute("CloudSearch")(spec)
        self._search.bind(geometry_model)

    def pops(self) -> tuple[int, ...]:
        """Heap nodes refined so far, per stage: blocks, blocks expanded, voxels' own bounds, Coal queries."""
        return tuple(int(n) for n in self._search.pops())

    @staticmethod
    def available() -> bool:
        """Whether the compiled module has the search at this interface."""
        abi = coal_results.compiled_attribute("CLOUD_SEARCH_ABI")
        return coal_results.compiled_attribute("CloudSearch") is not None and abi == CLOUD_SEARCH_ABI

    def block_bounds(self, geometry_data: pin.GeometryData, cloud: Any, out: np.ndarray) -> None:
        """The (G, B) block bounds of every geometry against ``cloud``'s block spheres into ``out`` (:mod:`.cloud`)."""
        self._search.block_bounds(
            geometry_data, _pose(cloud), np.ascontiguousarray(cloud.block_centres),
            np.ascontiguousarray(cloud.block_radius, dtype=float), float(cloud.radius), out,
        )  # fmt: skip

    def search(
        self,
        geometry_model: pin.GeometryModel,
        geometry_data: pin.GeometryData,
        geoms: np.ndarray,
        cloud: Any,
        bounds: np.ndarray,
        request: Any,
        out: np.ndarray,
    ) -> tuple[int, int, int]:
        """Rows [d, p₁, p₂, n] of the geometries ``geoms`` against ``cloud`` into ``out``; (queries, uncertified, failed).

        ``bounds``: the (G, B) block bounds of every geometry; placements as in ``geometry_data``.
        The search runs in the cloud's frame (its centres as voxelised, never transformed per step).
        """
        n, unc, failed = self._search.search(
            geometry_model, geometry_data, np.ascontiguousarray(geoms, dtype=np.int64), _pose(cloud),
            np.ascontiguousarray(cloud.centres), np.ascontiguousarray(cloud.block_centres),
            np.ascontiguousarray(cloud.block_radius, dtype=float), cloud.block_start, cloud.block_end,
            float(cloud.radius), np.ascontiguousarray(bounds), float(request.gjk_tolerance),
            float(request.epa_tolerance), out,
        )  # fmt: skip
        return int(n), int(unc), int(failed)
