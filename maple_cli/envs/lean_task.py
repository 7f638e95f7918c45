"""Exact, faster versions of robosuite task code that runs once per control step.

Under the lean control loop the substeps are cheap, and what is left of a step is largely
robosuite's task code in Python: rewards that look up geom names contact by contact. The
mixin here gives a task the same answers from integer ids. It is off by default
(`lean_task_code`); PrimitiveEnv switches it on together with the lean loop, so
`task.control_loop: robosuite` runs robosuite's own code throughout, and the equivalence
tests (tests/test_lean_task.py, tests/test_lean_loop.py) compare the two.
"""

from __future__ import annotations

from robosuite.models.base import MujocoModel


class LeanTaskCode:
    """Mixin for a robosuite MujocoEnv (listed before it): `check_contact` from geom ids."""

    lean_task_code: bool = False
    """True: the methods below answer from cached ids; False: robosuite's own run."""

    def _setup_references(self) -> None:
        super()._setup_references()
        # robosuite reloads the model (new ids) on a hard reset, which calls this again
        self._lean_geom_ids: dict = {}

    def _lean_ids(self, geoms) -> frozenset[int] | None:
        """The geom ids of robosuite's geom argument (a name, names or a model's contact
        geoms); names the model lacks match nothing, as in robosuite's name test."""
        if geoms is None:
            return None
        key = id(geoms) if isinstance(geoms, MujocoModel) else geoms
        if isinstance(key, list):
            key = tuple(key)
        hit = self._lean_geom_ids.get(key)
        if hit is not None and (not isinstance(geoms, MujocoModel) or hit[0] is geoms):
            return hit[1]
        names = [geoms] if type(geoms) is str else geoms
        if isinstance(geoms, MujocoModel):
            names = geoms.contact_geoms
        wanted = set(names)
        model = self.sim.model
        ids = frozenset(i for i in range(model.ngeom) if model.geom_id2name(i) in wanted)
        self._lean_geom_ids[key] = (geoms, ids)
        return ids

    def check_contact(self, geoms_1, geoms_2=None) -> bool:
        """robosuite's `check_contact`: is any geom of geoms_1 touching one of geoms_2 (or
        anything, when None)? The same set logic over the same contacts, on ids."""
        if not self.lean_task_code:
            return super().check_contact(geoms_1, geoms_2)
        data = self.sim.data
        if data.ncon == 0:
            return False
        try:
            a, b = self._lean_ids(geoms_1), self._lean_ids(geoms_2)
        except TypeError:  # an argument robosuite takes but no cache key fits (a set, ...)
            return super().check_contact(geoms_1, geoms_2)
        for g1, g2 in data._data.contact.geom.tolist():
            if b is None:
                if g1 in a or g2 in a:
                    return True
            elif (g1 in a and g2 in b) or (g2 in a and g1 in b):
                return True
        return False
