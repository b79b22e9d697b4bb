# Light and shadow linking (Object > Shading > Light Linking), computed as Blender's depsgraph
# computes it for Cycles (docs/scene-support.md, "Light and shadow linking").
"""Each emitter (a light, or a mesh with emission) may name a receiver collection and a blocker
collection. Blender turns these into bit sets, and so does this module, so that the core tests
one bit per (light, surface) pair:

- every emitter collection gets a bit (emitters naming the same collection share it);
- every object listed in such a collection gets a *set*: the pair (collections that include it,
  collections that exclude it); objects with the same pair share the set's id, 1..63, and every
  object listed nowhere has set 0;
- an emitter's membership mask has bit s when set s includes its collection, or, if no set
  includes it, every bit except the sets that exclude it (so set 0 is lit only by emitters whose
  collection includes nobody).

An emitter lights a surface when bit (surface's receiver set) of its light membership is on, and a
surface casts a shadow from it when bit (surface's blocker set) of its shadow membership is on.
An object in a collection inherits the link state of the first-level child collection it sits in
(or its own entry's state), as Blender's depsgraph_light_linking.cc walks them; an instanced
object takes its instancer's set when the instancer has one. Past 64 collections or 63 sets the
rest are ignored with a warning, as Blender prints.
"""

ALL = (1 << 64) - 1
_MAX_SET = 63
_MAX_COLLECTIONS = 64


def session_uid(idblock):
    """The original ID's session uid (what linking is keyed by)."""
    orig = getattr(idblock, "original", None) or idblock
    return int(getattr(orig, "session_uid", 0) or 0)


def _collection_objects(coll):
    """(link state, object) for every object the collection reaches, nested ones with the state
    of their first-level child collection."""
    out = []

    def inner(c, state):
        for child in c.children:
            inner(child, state)
        for ob in c.objects:
            out.append((state, ob))

    for child, cc in zip(coll.children, coll.collection_children):
        inner(child, cc.light_linking.link_state)
    for ob, co in zip(coll.objects, coll.collection_objects):
        out.append((co.light_linking.link_state, ob))
    return out


class _Relation:
    """One of the two relations (receivers or blockers)."""

    def __init__(self, what):
        self.what = what
        self.collection_bit = {}  # collection session uid -> bit (0: over the limit)
        self.emitter_collection = {}  # emitter object uid -> collection uid
        self.object_masks = {}  # object uid -> [include mask, exclude mask]
        self.object_set = {}  # object uid -> set id (1..63)
        self.membership = {}  # collection uid -> membership mask
        self.overflow = False

    def add_emitter(self, emitter_uid, coll):
        cuid = session_uid(coll)
        self.emitter_collection[emitter_uid] = cuid
        if cuid in self.collection_bit:
            return
        n = len(self.collection_bit)
        bit = (1 << n) if n < _MAX_COLLECTIONS else 0
        self.overflow |= bit == 0
        self.collection_bit[cuid] = bit
        if not bit:
            return
        for state, ob in _collection_objects(coll):
            m = self.object_masks.setdefault(session_uid(ob), [0, 0])
            if state == "INCLUDE":
                m[0] |= bit
                m[1] &= ~bit
            else:
                m[1] |= bit
                m[0] &= ~bit

    def build(self):
        set_ids = {}
        included = {c: 0 for c in self.collection_bit}
        excluded = {c: 0 for c in self.collection_bit}
        for ob, (inc, exc) in self.object_masks.items():
            sid = set_ids.get((inc, exc))
            if sid is None:
                sid = len(set_ids) + 1
                if sid > _MAX_SET:
                    self.overflow = True
                    continue
                set_ids[(inc, exc)] = sid
            self.object_set[ob] = sid
            for c, bit in self.collection_bit.items():
                if bit & inc:
                    included[c] |= 1 << sid
                if bit & exc:
                    excluded[c] |= 1 << sid
        for c, bit in self.collection_bit.items():
            self.membership[c] = ((included[c] or ALL) & ~excluded[c]) if bit else ALL

    def emitter_mask(self, emitter_uid):
        c = self.emitter_collection.get(emitter_uid)
        return ALL if c is None else self.membership[c]

    def object_set_id(self, obj_uid, parent_uid=0):
        if parent_uid:
            s = self.object_set.get(parent_uid, 0)
            if s:
                return s
        return self.object_set.get(obj_uid, 0)


class Linking:
    """The scene's light and shadow linking: build once per export, then query by session uid."""

    def __init__(self, depsgraph=None, warnings=None):
        self.receivers = _Relation("light linking")
        self.blockers = _Relation("shadow linking")
        if depsgraph is None:
            return
        seen = set()
        for idb in getattr(depsgraph, "ids", ()):
            orig = getattr(idb, "original", None) or idb
            ll = getattr(orig, "light_linking", None)
            if ll is None or not hasattr(orig, "session_uid"):
                continue
            uid = session_uid(orig)
            if uid in seen:
                continue
            seen.add(uid)
            if ll.receiver_collection is not None:
                self.receivers.add_emitter(uid, ll.receiver_collection)
            if ll.blocker_collection is not None:
                self.blockers.add_emitter(uid, ll.blocker_collection)
        for rel in (self.receivers, self.blockers):
            rel.build()
            if rel.overflow and warnings is not None:
                warnings.add(f"More than {_MAX_COLLECTIONS} {rel.what} collections or {_MAX_SET} "
                             f"sets: the rest are ignored, as in Blender",
                             key=("linking-overflow", rel.what))

    @property
    def used(self):
        return bool(self.receivers.collection_bit or self.blockers.collection_bit)

    def emitter(self, obj_uid):
        """(light membership, shadow membership) of an emitter object."""
        return self.receivers.emitter_mask(obj_uid), self.blockers.emitter_mask(obj_uid)

    def surface(self, obj_uid, parent_uid=0):
        """(receiver set, blocker set) of a mesh object (instanced: its instancer's first)."""
        return (self.receivers.object_set_id(obj_uid, parent_uid),
                self.blockers.object_set_id(obj_uid, parent_uid))


NONE = Linking()
