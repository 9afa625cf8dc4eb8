"""ccbf_manip.decompose: collision="decomposed" (CoACD parts, cached on disk)."""

from __future__ import annotations

import numpy as np
import pytest

import ccbf_manip as cm


@pytest.mark.heavy
@pytest.mark.timeout(3600)
def test_decomposed_parts_sit_inside_the_hulls_and_are_cached(tmp_path, monkeypatch):
    """Each part is a convex piece of its mesh, so no distance is below the hull's; the second
    load reads the cache."""
    monkeypatch.setenv("CCBF_MANIP_CACHE", str(tmp_path))
    dec = cm.load_robot("ur5", collision="decomposed")
    hull = cm.load_robot("ur5")
    names = [g.name for g in dec.collision_model.geometryObjects]
    assert len(names) > len(hull.collision_model.geometryObjects)
    assert all(n.split("#")[0] in {g.name for g in hull.collision_model.geometryObjects} for n in names)
    assert list((tmp_path / "coacd").glob("*.npz"))
    fd = cm.DistanceField(dec, None, self_collision=True)
    fh = cm.DistanceField(hull, None, self_collision=True)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = hull.random_configuration(rng)

        # per link pair, the smallest distance over the parts vs over the hulls
        def per_link(field, d):
            out = {}
            for k, (i, j) in enumerate(field.pairs.pair_geoms):
                key = frozenset((field.robot.geometry_link(int(i)), field.robot.geometry_link(int(j))))
                out[key] = min(out.get(key, np.inf), d[k])
            return out

        a, b = per_link(fd, fd.pair_distances(q)), per_link(fh, fh.pair_distances(q))
        assert all(a[k] >= b[k] - 1e-6 for k in b if k in a)
    import coacd

    def no_coacd(*args, **kwargs):
        raise AssertionError("CoACD ran although every mesh is cached")

    monkeypatch.setattr(coacd, "run_coacd", no_coacd)
    again = cm.load_robot("ur5", collision="decomposed")  # cached: no CoACD run
    assert [g.name for g in again.collision_model.geometryObjects] == names


def test_bad_collision_value_names_the_choices():
    with pytest.raises(ValueError, match="'convex', 'mesh' or 'decomposed'"):
        cm.load_robot("ur5", collision="hulls")
