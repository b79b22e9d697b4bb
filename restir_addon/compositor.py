# The Denoise checkbox for F12 (scene.restir.use_denoising): Blender's own OpenImageDenoise, the
# compositor's Denoise node (HDR on, fed by the Denoising Normal / Denoising Albedo passes), put
# into the scene's compositor tree without replacing it (docs/settings.md, Denoising).
#
# Cycles denoises inside the engine; a Python engine has no such hook before the compositor, so the
# denoiser is a node group inserted between each Render Layers node's Image output and whatever
# consumed it (Group Output, Viewer, File Output, a Glare node ...). Everything added is tagged
# (TAG on the node, the tree and the group), so "off" finds and removes exactly that and relinks
# the consumers to the Render Layers output; the user's other nodes and links are never touched.
# A scene without a compositor tree gets a small tagged one, deleted again by "off". What
# enabling changed in the scene's render settings is kept in an ID property (STATE_KEY) and
# restored by "off". A Render Layers Image that feeds the user's own Denoise node is left as it is
# (no double denoising). While the checkbox is on, handlers on the main thread (depsgraph updates,
# renders, file loads) add what is missing when the tree changes under it (ensure()).
import threading

import bpy

TAG = "restir_denoise"                  # ID property on everything added: "node", "tree" or "group"
GROUP_NAME = "RESTIR Denoise"           # the shared node group (Denoise + tiny-image bypass)
TREE_NAME = "RESTIR Denoising"          # the tree made for a scene that has none
STATE_KEY = "_restir_denoise_state"     # scene ID property ("_": hidden in Custom Properties)
# Bumped when the group's contents change: an older group in a .blend is rebuilt in place.
GROUP_VERSION = 1
_VERSION_KEY = "restir_denoise_version"
# OIDN gives meaningless values on tiny images (docs/settings.md, Denoising): below this many pixels
# in either direction the group passes the image through unchanged.
MIN_DENOISE_SIZE = 8

_AUX = (("Denoising Normal", "Normal"), ("Denoising Albedo", "Albedo"))


def _tagged(item, role):
    return item.get(TAG) == role


def _compositor_trees():
    return [t for t in bpy.data.node_groups
            if t.bl_idname == "CompositorNodeTree" and not _tagged(t, "group")]


def _build_group(group):
    """Group Input (Image, Normal, Albedo) -> Denoise (HDR) -> Group Output, with a switch that
    bypasses the Denoise node for images smaller than MIN_DENOISE_SIZE pixels."""
    group.nodes.clear()
    group.interface.clear()
    new_socket = group.interface.new_socket
    new_socket(name="Image", in_out="INPUT", socket_type="NodeSocketColor")
    new_socket(name="Normal", in_out="INPUT", socket_type="NodeSocketVector")
    new_socket(name="Albedo", in_out="INPUT", socket_type="NodeSocketColor")
    new_socket(name="Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    nodes, link = group.nodes, group.links.new

    gin = nodes.new("NodeGroupInput")
    gin.location = (-500, 0)
    dn = nodes.new("CompositorNodeDenoise")
    dn.name = dn.label = "Denoise"
    dn.location = (-150, 0)
    dn.inputs["HDR"].default_value = True
    link(gin.outputs["Image"], dn.inputs["Image"])
    link(gin.outputs["Normal"], dn.inputs["Normal"])
    link(gin.outputs["Albedo"], dn.inputs["Albedo"])

    # min(width, height) > MIN_DENOISE_SIZE - 0.5 ? denoised : raw
    info = nodes.new("CompositorNodeImageInfo")
    info.location = (-300, -300)
    sep = nodes.new("ShaderNodeSeparateXYZ")
    sep.location = (-150, -300)
    smaller = nodes.new("ShaderNodeMath")
    smaller.operation = "MINIMUM"
    smaller.location = (0, -300)
    big = nodes.new("ShaderNodeMath")
    big.operation = "GREATER_THAN"
    big.inputs[1].default_value = MIN_DENOISE_SIZE - 0.5
    big.label = f"At least {MIN_DENOISE_SIZE} px"
    big.location = (150, -300)
    switch = nodes.new("CompositorNodeSwitch")
    switch.name = switch.label = "Skip Tiny Images"
    switch.location = (300, 0)
    link(gin.outputs["Image"], info.inputs[0])
    link(info.outputs["Resolution"], sep.inputs[0])
    link(sep.outputs["X"], smaller.inputs[0])
    link(sep.outputs["Y"], smaller.inputs[1])
    link(smaller.outputs[0], big.inputs[0])
    link(big.outputs[0], switch.inputs["Switch"])
    link(gin.outputs["Image"], switch.inputs["Off"])
    link(dn.outputs["Image"], switch.inputs["On"])

    out = nodes.new("NodeGroupOutput")
    out.location = (500, 0)
    link(switch.outputs[0], out.inputs[0])
    group[TAG] = "group"
    group[_VERSION_KEY] = GROUP_VERSION
    return group


def denoise_group():
    """The shared RESTIR Denoise node group (made, or rebuilt when older than GROUP_VERSION)."""
    for g in bpy.data.node_groups:
        if g.bl_idname == "CompositorNodeTree" and _tagged(g, "group"):
            if g.get(_VERSION_KEY) != GROUP_VERSION:
                _build_group(g)
            return g
    return _build_group(bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree"))


def _denoise_nodes(tree):
    return [n for n in tree.nodes if n.bl_idname == "CompositorNodeGroup" and _tagged(n, "node")]


def _renders_scene(node, scene):
    return node.bl_idname == "CompositorNodeRLayers" and node.scene in (None, scene) and \
        not node.mute


def _link_aux(tree, node, rl):
    """Denoising Normal / Albedo of rl into node's Normal / Albedo, where not linked yet (the
    Render Layers node only has these outputs while the engine registers the passes). Returns
    how many links were made."""
    made = 0
    for out_name, in_name in _AUX:
        sock = rl.outputs.get(out_name)
        if sock is not None and not node.inputs[in_name].is_linked:
            tree.links.new(sock, node.inputs[in_name])
            made += 1
    return made


def _relink_aux(tree):
    """_link_aux for every Denoise group of tree (after the engine changed to RESTIR, or its
    Denoising Data was switched on). Returns how many links were made."""
    made = 0
    for node in _denoise_nodes(tree):
        rl = _source_of(tree, node)
        if rl is not None:
            made += _link_aux(tree, node, rl)
    return made


def _source_of(tree, node):
    """The Render Layers node feeding node's Image input, or None."""
    for ln in tree.links:
        if ln.to_node == node and ln.to_socket.identifier == node.inputs["Image"].identifier:
            return ln.from_node if ln.from_node.bl_idname == "CompositorNodeRLayers" else None
    return None


def _image_links(tree, rl):
    image = rl.outputs["Image"]
    return [ln for ln in tree.links
            if ln.from_node == rl and ln.from_socket.identifier == image.identifier]


def _to_reroute(tree, scene):
    """[(Render Layers node, its Image links to move behind a Denoise group)] for the Render
    Layers nodes of scene. A link into our group stays, and so does one into a Denoise node of
    the user's own (that image is denoised already; routing it through ours would denoise it
    twice)."""
    out = []
    for rl in [n for n in tree.nodes if _renders_scene(n, scene)]:
        links = [ln for ln in _image_links(tree, rl) if not _tagged(ln.to_node, "node") and
                 ln.to_node.bl_idname != "CompositorNodeDenoise"]
        if links:
            out.append((rl, links))
    return out


def _insert(tree, scene, group):
    """A tagged Denoise group node after every Render Layers node (of scene) whose Image output
    feeds something (_to_reroute), which then reads the group's output. Returns how many group
    nodes were inserted."""
    inserted = 0
    for rl, links in _to_reroute(tree, scene):
        image = rl.outputs["Image"]
        existing = [ln.to_node for ln in _image_links(tree, rl) if _tagged(ln.to_node, "node")]
        if existing:
            node = existing[0]
        else:
            node = tree.nodes.new("CompositorNodeGroup")
            node.node_tree = group
            node.name = node.label = GROUP_NAME
            node.location = (rl.location.x + rl.width + 40, rl.location.y)
            node[TAG] = "node"
            tree.links.new(image, node.inputs["Image"])
            inserted += 1
        for ln in links:
            to_socket = ln.to_socket
            tree.links.remove(ln)
            tree.links.new(node.outputs["Image"], to_socket)
        _link_aux(tree, node, rl)
    return inserted


def _new_tree(scene, view_layer_name, group):
    tree = bpy.data.node_groups.new(TREE_NAME, "CompositorNodeTree")
    tree[TAG] = "tree"
    tree.interface.new_socket(name="Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    rl = tree.nodes.new("CompositorNodeRLayers")
    rl.scene = scene
    rl.layer = view_layer_name
    rl.location = (-500, 0)
    out = tree.nodes.new("NodeGroupOutput")
    out.location = (200, 0)
    tree.links.new(rl.outputs["Image"], out.inputs[0])
    _insert(tree, scene, group)
    return tree


def is_applied(scene):
    """True when the scene's compositor tree denoises (a tagged Denoise group is in it)."""
    tree = scene.compositing_node_group
    return tree is not None and bool(_denoise_nodes(tree))


def not_applied_reason(scene):
    """Why the checkbox is on but the current tree has no Denoise group (for the panel), or None."""
    if not scene.restir.use_denoising or is_applied(scene):
        return None
    tree = scene.compositing_node_group
    if tree is None or _to_reroute(tree, scene):
        return "Denoise is applied at the next update"
    if any(ln.to_node.bl_idname == "CompositorNodeDenoise"
           for rl in tree.nodes if _renders_scene(rl, scene) for ln in _image_links(tree, rl)):
        return "The compositor tree denoises with its own Denoise node"
    return "Nothing in the compositor tree uses the render's Image"


def _update_render_passes(scene):
    # The Render Layers node gets its Denoising outputs from the engine's pass registration.
    for vl in scene.view_layers:
        try:
            vl.update_render_passes()
        except Exception:  # noqa: BLE001 - not available in every context (e.g. while drawing)
            pass


def apply(scene, view_layer=None):
    """Denoise F12 renders of scene (idempotent). Returns the number of Denoise nodes added.

    view_layer: the layer a new tree renders when the scene has no compositor tree (default:
    the scene's first view layer)."""
    settings = scene.restir
    if STATE_KEY not in scene:
        scene[STATE_KEY] = {"use_compositing": bool(scene.render.use_compositing),
                            "use_denoising_passes": bool(settings.use_denoising_passes),
                            "created_tree": ""}
    if not settings.use_denoising_passes:
        settings.use_denoising_passes = True
        _update_render_passes(scene)
    group = denoise_group()
    tree = scene.compositing_node_group
    if tree is None:
        layer = view_layer.name if view_layer is not None else scene.view_layers[0].name
        tree = _new_tree(scene, layer, group)
        scene.compositing_node_group = tree
        scene[STATE_KEY]["created_tree"] = tree.name
        added = len(_denoise_nodes(tree))
    else:
        added = _insert(tree, scene, group)
        _relink_aux(tree)   # aux links the engine's passes made possible since
    if not scene.render.use_compositing:  # an unchanged write would still tag an update
        scene.render.use_compositing = True
    return added


def _remove_from(tree):
    """Remove the tagged Denoise nodes of tree, relinking their consumers to their source."""
    removed = 0
    for node in _denoise_nodes(tree):
        src = None
        for ln in tree.links:
            if ln.to_node == node and ln.to_socket.identifier == node.inputs["Image"].identifier:
                src = ln.from_socket
        targets = [ln.to_socket for ln in tree.links if ln.from_node == node]
        tree.nodes.remove(node)
        if src is not None:
            for to_socket in targets:
                tree.links.new(src, to_socket)
        removed += 1
    return removed


def remove(scene):
    """Undo apply(): the Denoise nodes leave the compositor trees (also one the scene no longer
    uses, but not a tree another scene denoises with), a tree apply() made is deleted, and the
    render settings it changed are restored. Returns the number of Denoise nodes removed."""
    removed = 0
    state = scene.get(STATE_KEY)
    created = state.get("created_tree", "") if state is not None else ""
    others = [s.compositing_node_group for s in bpy.data.scenes
              if s != scene and s.restir.use_denoising and s.compositing_node_group is not None]
    for tree in _compositor_trees():
        if any(tree == o for o in others):
            continue
        if created and tree.name == created and _tagged(tree, "tree"):
            if scene.compositing_node_group == tree:
                scene.compositing_node_group = None
            if tree.users == 0:
                removed += len(_denoise_nodes(tree))
                bpy.data.node_groups.remove(tree)
                continue
        removed += _remove_from(tree)
    for g in list(bpy.data.node_groups):
        if _tagged(g, "group") and g.users == 0:
            bpy.data.node_groups.remove(g)
    if state is not None:
        # Only what apply() changed goes back (a setting the user changed since stays).
        if not state.get("use_compositing", True):
            scene.render.use_compositing = False
        if not state.get("use_denoising_passes", True):
            scene.restir.use_denoising_passes = False
            _update_render_passes(scene)
        del scene[STATE_KEY]
    return removed


def sync(scene, view_layer=None):
    """Make the scene's compositor tree match scene.restir.use_denoising."""
    if scene.restir.use_denoising:
        apply(scene, view_layer)
    elif STATE_KEY in scene or is_applied(scene):
        remove(scene)


def _needs_apply(scene):
    """Checkbox on, and the current tree has no Denoise group but a Render Layers Image that
    _insert would route through one (or there is no tree at all)."""
    settings = getattr(scene, "restir", None)
    if settings is None or not settings.use_denoising or is_applied(scene):
        return False
    tree = scene.compositing_node_group
    return tree is None or bool(_to_reroute(tree, scene))


def ensure(scene):
    """For edits, renders and loaded files: a scene whose checkbox is on but whose current
    compositor tree has no Denoise node (another tree assigned, or a tree made after the checkbox)
    gets one; an applied tree only gets the albedo/normal links the passes made possible. Links
    the user made from Render Layers past the Denoise node (a noisy Viewer) are left alone."""
    settings = getattr(scene, "restir", None)
    if settings is None or not settings.use_denoising:
        return
    if _needs_apply(scene):
        apply(scene)
    elif is_applied(scene):
        _relink_aux(scene.compositing_node_group)


@bpy.app.handlers.persistent
def _on_load_post(*_args):
    for scene in bpy.data.scenes:
        try:
            ensure(scene)
        except Exception:  # noqa: BLE001 - a handler must not break file loading
            import traceback
            traceback.print_exc()


@bpy.app.handlers.persistent
def _on_render_pre(scene, *_args):
    # Command-line and scripted renders call this on the main thread, where bpy data may be
    # edited. An interactive F12 calls it from the render job's thread: no edits there (the UI's
    # Denoise panel shows when the tree needs the checkbox toggled).
    if threading.current_thread() is not threading.main_thread():
        return
    try:
        ensure(scene)
    except Exception:  # noqa: BLE001 - never stop a render
        import traceback
        traceback.print_exc()


_in_update = False


@bpy.app.handlers.persistent
def _on_depsgraph_update_post(scene, *_args):
    # Main thread, after edits in the UI or by scripts (assigning another compositor tree, making
    # one, switching the engine to RESTIR): the checkbox keeps its meaning without a toggle.
    # Cheap when nothing is to be done (a property read and a walk over the tree's links); ensure()
    # writes only what is missing, so the update it causes finds nothing to do (no loop), and it
    # never re-routes links the user made on purpose.
    global _in_update
    if _in_update or threading.current_thread() is not threading.main_thread():
        return
    try:
        _in_update = True
        ensure(scene)  # writes only what is missing (the group, or albedo/normal links)
    except Exception:  # noqa: BLE001 - a handler must not raise into Blender
        import traceback
        traceback.print_exc()
    finally:
        _in_update = False


_HANDLERS = ((bpy.app.handlers.load_post, _on_load_post),
             (bpy.app.handlers.render_pre, _on_render_pre),
             (bpy.app.handlers.depsgraph_update_post, _on_depsgraph_update_post))


def register():
    for hlist, fn in _HANDLERS:
        if fn not in hlist:
            hlist.append(fn)


def unregister():
    for hlist, fn in _HANDLERS:
        while fn in hlist:
            hlist.remove(fn)
