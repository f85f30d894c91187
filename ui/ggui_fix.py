"""GGUI 1.7.4's Mesh shaders, rewritten for the software Vulkan driver (lavapipe, Mesa 22.3);
the installed wheel is not touched: `LeakFreeWindow` is ti.ui.Window reading its shaders from a
private copy of Taichi's shaders folder, and it replaces ti.ui.Window on import, so the app's
window and the offscreen renderer both use it. Two rewrites, each checked against the stock
shader's shape (another Taichi: a warning, and that shader stays stock):

- The leak. Resident memory grew about 0.3 MB for every scene.mesh() drawn, 9 MB a second at
  30 frames a second: GGUI builds a new mesh renderable every frame and binds the cached
  pipeline afresh; lavapipe then specialises the vertex shader on the uniform its `if` tests,
  compiles a new variant with LLVM and never frees it (counted: two compiles a frame; heaptrack:
  the blocks live on lavapipe's queue thread). The vertex shader without that branch (the same
  colour, chosen by OpSelect) gives lavapipe nothing to specialise: memory stays flat, the
  pictures are bit for bit the same.
- The fill. The stock fragment shader lights every pixel in a loop over the point lights, read
  from a storage buffer: on lavapipe that costs about 38 ms a 1024 x 768 window filled (a
  colour-only shader, 2 ms), so the ground alone cost 19 ms a frame. The renderers light the
  vertices instead (render.Frame.light_vertices) and draw without point lights and with a
  white ambient, where the stock shader's output is the vertex colour exactly; the fragment
  shader here writes that colour and nothing else (_color_only_mesh_frag), the same bits.
"""
import atexit
import os
import shutil
import struct
import tempfile
import warnings

import taichi as ti
from taichi._lib import core as _ti_core
from taichi.lang.impl import default_cfg as _default_cfg, get_runtime as _get_runtime
from taichi.ui.utils import check_ggui_availability as _check_ggui

_StockWindow = getattr(ti.ui.Window, "stock_window", ti.ui.Window)   # safe to run twice


def _instructions(spv):
    """A SPIR-V module as (its words, [[opcode, operand, ...] for each instruction after the
    five-word header]), or (None, None) if it is not one."""
    if len(spv) % 4:
        return None, None
    w = struct.unpack(f"<{len(spv) // 4}I", spv)
    if len(w) < 5 or w[0] != 0x07230203:
        return None, None
    ins, i = [], 5
    while i < len(w):
        n = w[i] >> 16
        if n == 0 or i + n > len(w):
            return None, None
        ins.append([w[i] & 0xFFFF] + list(w[i + 1:i + n]))
        i += n
    return w, ins


def _branch_free_mesh_vert(spv):
    """Taichi 1.7.4's Mesh_vk_vert.spv ends with
        if (ubo_renderable.use_per_vertex_color == 0) selected_color = vec4(color, 1.0);
        else selected_color = in_color;
    Return the module with that if/else replaced by the branch-free (OpSelect, same bits)
        selected_color = mix(in_color, vec4(color, 1.0), bvec4(use_per_vertex_color == 0));
    or None if the shader is not shaped like that (another Taichi): the caller then keeps the
    stock shaders. lavapipe (Mesa 22.3) "inlines" a uniform that an `if` tests and JIT-compiles
    a new shader variant, never freed, every time the pipeline is bound, and GGUI binds it
    afresh for every scene.mesh() every frame; without the branch there is nothing to inline."""
    LOAD, STORE, COMPOSITE, SELECT, TYPE_BOOL, TYPE_VECTOR = 61, 62, 80, 169, 20, 23
    SEL_MERGE, LABEL, BRANCH, BRANCH_COND = 247, 248, 249, 250
    w, ins = _instructions(spv)
    if ins is None:
        return None
    ops = [x[0] for x in ins]
    if ops.count(SEL_MERGE) != 1 or ops.count(TYPE_BOOL) != 1:
        return None
    m = ops.index(SEL_MERGE)
    merge, br = ins[m][1], ins[m + 1]
    if br[0] != BRANCH_COND or len(br) != 4:
        return None
    cond, then_label, else_label = br[1:]

    def arm(start, label):      # label, side-effect-free body, one store, branch to merge
        if ins[start][:2] != [LABEL, label]:
            return None
        j = start + 1
        while ins[j][0] not in (STORE, LABEL, BRANCH, BRANCH_COND, SEL_MERGE):
            j += 1
        if ins[j][0] != STORE or len(ins[j]) != 3 or ins[j + 1] != [BRANCH, merge]:
            return None
        return ins[start + 1:j], ins[j][1], ins[j][2], j + 2

    t = arm(m + 2, then_label)
    e = t and arm(t[3], else_label)
    if not e or t[1] != e[1] or ins[e[3]] != [LABEL, merge]:
        return None
    ptr, a, b = t[1], t[2], e[2]
    types = {x[2]: x[1] for x in ins if x[0] in (LOAD, COMPOSITE) and len(x) > 2}
    vec_t = types.get(a)
    if vec_t is None or types.get(b) != vec_t or not any(
            x[0] == TYPE_VECTOR and x[1] == vec_t and x[3] == 4 for x in ins):
        return None
    bvec4, cond4, sel = w[3], w[3] + 1, w[3] + 2          # three fresh ids
    out = ins[:m] + t[0] + e[0] + [[COMPOSITE, bvec4, cond4, cond, cond, cond, cond],
                                   [SELECT, vec_t, sel, cond4, a, b],
                                   [STORE, ptr, sel]] + ins[e[3] + 1:]
    out.insert(ops.index(TYPE_BOOL) + 1, [TYPE_VECTOR, bvec4, ins[ops.index(TYPE_BOOL)][1], 4])
    words = list(w[:5])
    words[3] = w[3] + 3
    for x in out:
        words += [(len(x) << 16) | x[0]] + x[1:]
    return struct.pack(f"<{len(words)}I", *words)


def _color_only_mesh_frag(spv):
    """Taichi 1.7.4's Mesh_vk_frag.spv computes
        out_color = vec4(ambient_light * selected_color.rgb + (a loop over the point lights,
                         read from a storage buffer), selected_color.a);
    Return the module with main's body replaced by
        out_color = selected_color;
    which is the same colour, bit for bit, with a white ambient light and no point light (as
    render.py draws), and its other functions and debug names dropped; its declarations (the
    bindings GGUI's pipeline layout is checked against) are kept. None if the shader is not
    shaped like that (another Taichi): the caller then keeps the stock shader."""
    NAME_OPS = (3, 4, 5, 6, 7, 8, 330)      # OpSource.., OpName, OpMemberName, OpString, OpLine..
    ENTRY, FUNCTION, LABEL, DECORATE, VARIABLE, POINTER, LOCATION = 15, 54, 248, 71, 59, 32, 30
    LOAD, STORE, RETURN, FUNCTION_END, INPUT, OUTPUT = 61, 62, 253, 56, 1, 3
    w, ins = _instructions(spv)
    if ins is None:
        return None
    ops = [x[0] for x in ins]
    if ops.count(ENTRY) != 1 or FUNCTION not in ops:
        return None
    main = ins[ops.index(ENTRY)][2]
    at = {x[1]: x[3] for x in ins if x[0] == DECORATE and len(x) == 4 and x[2] == LOCATION}
    var = {x[2]: (x[1], x[3]) for x in ins if x[0] == VARIABLE and len(x) >= 4}   # id: type, class
    ptr = {x[1]: x[3] for x in ins if x[0] == POINTER and len(x) == 4}             # id: pointee
    color = [v for v, (t, c) in var.items() if c == INPUT and at.get(v) == 3]
    out = [v for v, (t, c) in var.items() if c == OUTPUT and at.get(v) == 0]
    if len(color) != 1 or len(out) != 1:
        return None
    vec4 = ptr.get(var[color[0]][0])
    if vec4 is None or ptr.get(var[out[0]][0]) != vec4 or not any(
            x[0] == 23 and x[1] == vec4 and x[3] == 4 for x in ins):     # OpTypeVector .. 4
        return None
    first = ops.index(FUNCTION)
    head = [x for x in ins[:first] if x[0] not in NAME_OPS]
    fn = [x for x in ins[first:] if x[0] == FUNCTION and x[2] == main]
    if len(fn) != 1:
        return None
    loaded = w[3]                                           # one fresh id
    body = [fn[0], [LABEL, loaded + 1], [LOAD, vec4, loaded, color[0]], [STORE, out[0], loaded],
            [RETURN], [FUNCTION_END]]
    words = list(w[:5])
    words[3] = w[3] + 2
    for x in head + body:
        words += [(len(x) << 16) | x[0]] + x[1:]
    return struct.pack(f"<{len(words)}I", *words)


_ggui_shader_root = []


def ggui_package_path():
    """A private copy of taichi's shaders/ folder with the branch-free Mesh vertex shader and
    the colour-only Mesh fragment shader, made once per process and removed at exit; None if
    the vertex shader cannot be rewritten."""
    if not _ggui_shader_root:
        src = os.path.join(os.path.dirname(ti.__file__), "shaders")
        with open(os.path.join(src, "Mesh_vk_vert.spv"), "rb") as f:
            vert = _branch_free_mesh_vert(f.read())
        with open(os.path.join(src, "Mesh_vk_frag.spv"), "rb") as f:
            frag = _color_only_mesh_frag(f.read())
        if frag is None:
            warnings.warn("GGUI: unexpected Mesh_vk_frag.spv, stock fragment shader kept (on "
                          "lavapipe a frame then costs about 38 ms more a window filled)")
        root = None
        if vert is not None:
            root = tempfile.mkdtemp(prefix="ggui-shaders-")
            atexit.register(shutil.rmtree, root, True)
            shutil.copytree(src, os.path.join(root, "shaders"))
            for name, spv in (("Mesh_vk_vert.spv", vert), ("Mesh_vk_frag.spv", frag)):
                if spv is not None:
                    with open(os.path.join(root, "shaders", name), "wb") as f:
                        f.write(spv)
        _ggui_shader_root.append(root)
    return _ggui_shader_root[0]


class LeakFreeWindow(_StockWindow):
    """ti.ui.Window (same arguments and methods) whose GGUI reads its shaders from
    ggui_package_path(): same pictures, but on lavapipe no shader is recompiled and leaked per
    scene.mesh() per frame. Falls back to the stock shaders, with a warning, if they differ
    from Taichi 1.7.4's."""
    stock_window = _StockWindow

    def __init__(self, name, res, vsync=False, show_window=True, fps_limit=1000, pos=(100, 100)):
        path = ggui_package_path()
        if path is None:
            warnings.warn("GGUI: unexpected Mesh_vk_vert.spv, stock shaders kept (on lavapipe "
                          "every frame with a mesh leaks about 0.3 MB)")
            super().__init__(name, res, vsync=vsync, show_window=show_window,
                             fps_limit=fps_limit, pos=pos)
            return
        _check_ggui()                      # Taichi 1.7.4's Window.__init__, with package_path
        self.window = _ti_core.PyWindow(   # naming the patched copy instead of taichi's folder
            _get_runtime().prog, name, res, pos, vsync, show_window, fps_limit, path,
            _default_cfg().arch)


if not os.environ.get("TEARCLOTH_STOCK_GGUI"):     # set it to measure the leak (bench.soak --stock)
    ti.ui.Window = LeakFreeWindow       # app.py and GGUIRenderer both call ti.ui.Window(...)
