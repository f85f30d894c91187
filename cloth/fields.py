"""Fields allocated together and freed together. Taichi places every field allocated between
two kernel launches into one SNode tree, and a process holds at most about 500 trees (past
that it crashes); a tree of plain ti.field()s is never freed. So a cloth allocates all its
fields through one FieldGroup (one tree), finalized before any is used, and destroys it when
the cloth goes: resets, scene switches and test suites then run for as long as they like."""
import taichi as ti


class FieldGroup:
    def __init__(self):
        self.builder = ti.FieldsBuilder()
        self.tree = None

    def field(self, dtype, shape=()):
        return self._place(ti.field(dtype), shape)

    def vector(self, n, dtype, shape=()):
        return self._place(ti.Vector.field(n, dtype), shape)

    def _place(self, f, shape):
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        if shape:
            self.builder.dense(ti.axes(*range(len(shape))), shape).place(f)
        else:
            self.builder.place(f)
        return f

    def finalize(self):
        if self.tree is None:
            self.tree = self.builder.finalize()
        return self

    def destroy(self):
        if self.tree is not None:
            self.tree.destroy()
            self.tree = None


def group_of(make):
    """make(group) in a group of its own, finalized: for fields made after the cloth's."""
    g = FieldGroup()
    out = make(g)
    g.finalize()
    return out, g
