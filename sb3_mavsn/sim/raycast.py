"""Numba kernels of the renderer: exact ray casting against axis-aligned boxes, then shading.

Why this design: every surface in a scene is an axis-aligned box or the room shell, so a ray's
first hit is exact and cheap. Instead of testing every pixel against every box, each box is
projected to its screen-space bounding rectangle (clipped at the near plane) and only the
pixels inside it run the slab test: the cost is the projected area, not pixels x boxes.
The shell (floor, ceiling and outer walls) is intersected analytically for every pixel first.

Ray directions are not normalised: their camera-frame ``z`` is 1, so the ray parameter of a
hit *is* the depth along the optical axis (the z-buffer depth AI2-THOR reports).

Speed without changing a bit: one call draws every view of a step (:func:`render_views`);
per-pixel tables are laid out by component (``(3, P)``) and the per-pixel loops are written
branch-free (selects, not jumps), so LLVM vectorises them, with the same floating-point
operations in the same order as the scalar code they replaced (``tests/sim`` holds digests of
the outputs of that code).

Face codes: 0/1 the box's ``-x``/``+x`` side, 2/3 ``-y``/``+y`` (bottom/top), 4/5 ``-z``/``+z``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

NEAR = 0.02
"""Near-plane distance in metres; surfaces closer than this are not drawn."""
_BIG = 1e30


@njit(cache=True, fastmath=True)
def _cast_shell(
    c0: float,
    c1: float,
    c2: float,
    dirs: np.ndarray,
    bounds: np.ndarray,
    ceiling: float,
    depth: np.ndarray,
    inst: np.ndarray,
    face: np.ndarray,
) -> None:
    """First hit of every ray ``(3, P)`` with the shell: floor (instance 0), ceiling (1), outer walls (2)."""
    x0, z0, x1, z1 = bounds[0], bounds[1], bounds[2], bounds[3]
    for p in range(dirs.shape[1]):
        dx, dy, dz = dirs[0, p], dirs[1, p], dirs[2, p]
        # The wall (or floor / ceiling) each component points at; a zero component hits none.
        tx = ((x1 if dx > 0.0 else x0) - c0) / (dx if dx != 0.0 else 1.0)
        t = tx if dx != 0.0 else _BIG
        f = 1 if dx < 0.0 else 0
        tz = ((z1 if dz > 0.0 else z0) - c2) / (dz if dz != 0.0 else 1.0)
        nearer = (dz != 0.0) & (tz < t)
        t = tz if nearer else t
        f = (4 if dz > 0.0 else 5) if nearer else f
        ty = (-c1 if dy < 0.0 else ceiling - c1) / (dy if dy != 0.0 else 1.0)
        nearer = (dy != 0.0) & (ty < t)
        depth[p] = ty if nearer else t
        inst[p] = (0 if dy < 0.0 else 1) if nearer else 2
        face[p] = (3 if dy < 0.0 else 2) if nearer else f


@njit(cache=True, fastmath=True)
def _screen_rect(
    cam: np.ndarray,
    rotation: np.ndarray,
    focal: float,
    width: int,
    height: int,
    box: np.ndarray,
    corners: np.ndarray,
) -> tuple[int, int, int, int]:
    """Pixel rows ``i0..i1`` and columns ``j0..j1`` that can see ``box`` (empty when ``i0 > i1``).

    The bounding rectangle of the projected corners in front of the near plane and of the
    points where the box's edges cross it: it contains the whole visible projection.
    ``corners`` is ``(8, 3)`` scratch space.
    """
    n_front = 0
    for k in range(8):
        vx = (box[3] if k & 1 else box[0]) - cam[0]
        vy = (box[4] if k & 2 else box[1]) - cam[1]
        vz = (box[5] if k & 4 else box[2]) - cam[2]
        for c in range(3):
            corners[k, c] = rotation[0, c] * vx + rotation[1, c] * vy + rotation[2, c] * vz
        if corners[k, 2] >= NEAR:
            n_front += 1
    if n_front == 0:
        return 1, 0, 1, 0
    umin, umax, vmin, vmax = _BIG, -_BIG, _BIG, -_BIG
    for k in range(8):
        if corners[k, 2] >= NEAR:
            u = corners[k, 0] / corners[k, 2]
            v = corners[k, 1] / corners[k, 2]
            umin, umax = min(umin, u), max(umax, u)
            vmin, vmax = min(vmin, v), max(vmax, v)
    if n_front < 8:
        for k in range(8):
            for bit in (1, 2, 4):
                m = k | bit
                if m == k:
                    continue
                za, zb = corners[k, 2], corners[m, 2]
                if (za < NEAR) != (zb < NEAR):
                    s = (NEAR - za) / (zb - za)
                    u = (corners[k, 0] + s * (corners[m, 0] - corners[k, 0])) / NEAR
                    v = (corners[k, 1] + s * (corners[m, 1] - corners[k, 1])) / NEAR
                    umin, umax = min(umin, u), max(umax, u)
                    vmin, vmax = min(vmin, v), max(vmax, v)
    # Pixel j's centre sits at u = (j + 0.5 - W/2) / focal; rows grow downwards.
    j0 = max(0, int(np.floor(umin * focal + 0.5 * width - 0.5)))
    j1 = min(width - 1, int(np.ceil(umax * focal + 0.5 * width - 0.5)))
    i0 = max(0, int(np.floor(-vmax * focal + 0.5 * height - 0.5)))
    i1 = min(height - 1, int(np.ceil(-vmin * focal + 0.5 * height - 0.5)))
    if j0 > j1:
        return 1, 0, 1, 0
    return i0, i1, j0, j1


@njit(cache=True, fastmath=True)
def _cast_box(
    cam: np.ndarray,
    rotation: np.ndarray,
    focal: float,
    width: int,
    inv_dirs: np.ndarray,
    box: np.ndarray,
    ident: int,
    depth: np.ndarray,
    inst: np.ndarray,
    face: np.ndarray,
    corners: np.ndarray,
) -> tuple[int, int, int, int]:
    """Draw one box into the z-buffer ``depth`` ``(P,)`` with its instance id and faces.

    ``inv_dirs`` ``(3, P)`` holds ``1 / direction`` per pixel (a huge value for a zero component).
    Returns the screen rectangle that was tested (see :func:`_screen_rect`).
    """
    height = depth.shape[0] // width
    i0, i1, j0, j1 = _screen_rect(cam, rotation, focal, width, height, box, corners)
    _cast_rect(cam, width, inv_dirs, box, ident, depth, inst, face, i0, i1, j0, j1)
    return i0, i1, j0, j1


@njit(cache=True, fastmath=True)
def _cast_rect(
    cam: np.ndarray,
    width: int,
    inv_dirs: np.ndarray,
    box: np.ndarray,
    ident: int,
    depth: np.ndarray,
    inst: np.ndarray,
    face: np.ndarray,
    i0: int,
    i1: int,
    j0: int,
    j1: int,
) -> None:
    """Draw one box into the pixels of rows ``i0..i1`` and columns ``j0..j1`` (see :func:`_cast_box`)."""
    ax0, ax1 = box[0] - cam[0], box[3] - cam[0]
    ay0, ay1 = box[1] - cam[1], box[4] - cam[1]
    az0, az1 = box[2] - cam[2], box[5] - cam[2]
    for i in range(i0, i1 + 1):
        # One row's pixels as slices indexed from 0, and straight-line code (selects, no
        # short-circuit `and`, unconditional stores): in this form LLVM vectorises the loop.
        row = slice(i * width + j0, i * width + j1 + 1)
        inv_x, inv_y, inv_z = inv_dirs[0, row], inv_dirs[1, row], inv_dirs[2, row]
        row_depth, row_inst, row_face = depth[row], inst[row], face[row]
        for q in range(row_depth.shape[0]):
            ix, iy, iz = inv_x[q], inv_y[q], inv_z[q]
            ta, tb = ax0 * ix, ax1 * ix
            tmin, tmax, f = min(ta, tb), max(ta, tb), (0 if ix > 0 else 1)
            ta, tb = ay0 * iy, ay1 * iy
            lo, hi = min(ta, tb), max(ta, tb)
            f = (2 if iy > 0 else 3) if lo > tmin else f
            tmin = lo if lo > tmin else tmin
            tmax = min(tmax, hi)
            ta, tb = az0 * iz, az1 * iz
            lo, hi = min(ta, tb), max(ta, tb)
            f = (4 if iz > 0 else 5) if lo > tmin else f
            tmin = lo if lo > tmin else tmin
            tmax = min(tmax, hi)
            old = row_depth[q]
            hit = (tmin <= tmax) & (tmin >= NEAR) & (tmin < old)
            row_depth[q] = tmin if hit else old
            row_inst[q] = ident if hit else row_inst[q]
            row_face[q] = f if hit else row_face[q]


@njit(cache=True, fastmath=True)
def count_instance_pixels(
    cam: np.ndarray,
    rotation: np.ndarray,
    focal: float,
    width: int,
    dirs: np.ndarray,
    inv_dirs: np.ndarray,
    bounds: np.ndarray,
    ceiling: float,
    boxes: np.ndarray,
    box_inst: np.ndarray,
    targets: np.ndarray,
    counts: np.ndarray,
) -> None:
    """Pixels showing each box ``boxes[targets[t]]`` in the view of ``cam``, into ``counts[t]``.

    The counts of a whole view drawn without bodies (:func:`render_views`), cast only inside the
    bounding rectangle of the targets' screen rectangles: a box writes only pixels of its own
    rectangle, so no target shows outside, and inside every pixel is cast as in a whole view.
    ``dirs`` and ``inv_dirs`` are ``(3, P)`` of the view's orientation, ``rotation`` its rotation.
    """
    pixels = dirs.shape[1]
    height = pixels // width
    corners = np.empty((8, 3))
    i0, i1, j0, j1 = height, -1, width, -1
    for t in range(targets.shape[0]):
        a0, a1, b0, b1 = _screen_rect(cam, rotation, focal, width, height, boxes[targets[t]], corners)
        if a0 <= a1:
            i0, i1, j0, j1 = min(i0, a0), max(i1, a1), min(j0, b0), max(j1, b1)
    counts[:] = 0
    if i0 > i1:
        return
    depth = np.empty(pixels, dtype=np.float32)
    inst = np.empty(pixels, dtype=np.int32)
    face = np.empty(pixels, dtype=np.int8)
    for i in range(i0, i1 + 1):
        lo, hi = i * width + j0, i * width + j1 + 1
        _cast_shell(cam[0], cam[1], cam[2], dirs[:, lo:hi], bounds, ceiling, depth[lo:hi], inst[lo:hi], face[lo:hi])
    for k in range(boxes.shape[0]):
        a0, a1, b0, b1 = _screen_rect(cam, rotation, focal, width, height, boxes[k], corners)
        a0, a1, b0, b1 = max(a0, i0), min(a1, i1), max(b0, j0), min(b1, j1)
        if a0 <= a1 and b0 <= b1:
            _cast_rect(cam, width, inv_dirs, boxes[k], box_inst[k], depth, inst, face, a0, a1, b0, b1)
    for i in range(i0, i1 + 1):
        for p in range(i * width + j0, i * width + j1 + 1):
            for t in range(targets.shape[0]):
                if inst[p] == box_inst[targets[t]]:
                    counts[t] += 1


TEXTURE_TILE = 128
"""Texels per side of one procedural texture tile."""
TEXTURE_TILE_METRES = 2.0
"""Side of one texture tile on a surface (so a texel is about 1.6 cm)."""


def texture_tiles() -> np.ndarray:
    """The procedural patterns as ``(len(TEXTURES), TILE, TILE)`` values in [0, 1].

    Index order matches :data:`sb3_mavsn.world.catalog.TEXTURES`: plain, stripes, checker,
    noise (fabric), grain (wood), dots. Drawn once from a fixed seed: a texture is a lookup,
    not arithmetic, in the per-pixel loop.
    """
    n = TEXTURE_TILE
    u = (np.arange(n) + 0.5) * TEXTURE_TILE_METRES / n
    uu, vv = np.meshgrid(u, u, indexing="ij")
    rng = np.random.default_rng(7)
    coarse = rng.random((n // 2, n // 2))
    tiles = np.empty((6, n, n), dtype=np.float64)
    tiles[0] = 0.5
    tiles[1] = 0.5 + 0.5 * np.sin(uu * 16 * np.pi)
    tiles[2] = ((np.floor(uu * 4) + np.floor(vv * 4)) % 2).astype(np.float64)
    tiles[3] = 0.6 * rng.random((n, n)) + 0.4 * np.kron(coarse, np.ones((2, 2)))
    tiles[4] = 0.5 + 0.5 * np.sin((vv + 0.04 * np.sin(uu * 7 * np.pi)) * 28 * np.pi)
    fu, fv = (uu * 6) % 1 - 0.5, (vv * 6) % 1 - 0.5
    tiles[5] = (fu * fu + fv * fv < 0.09).astype(np.float64)
    return tiles


TILES = texture_tiles()
FACE_LIGHT = np.array([0.62, 0.80, 0.55, 1.0, 0.70, 0.88])
"""Light per face code: from above and slightly from +x/+z, with ambient."""


@njit(cache=True, fastmath=True)
def _shade(
    c0: float,
    c1: float,
    c2: float,
    dx: np.ndarray,
    dy: np.ndarray,
    dz: np.ndarray,
    depth: np.ndarray,
    inst: np.ndarray,
    face: np.ndarray,
    inst_color: np.ndarray,
    inst_texel: np.ndarray,
    inst_label: np.ndarray,
    tiles: np.ndarray,
    face_light: np.ndarray,
    rgb: np.ndarray,
    semantic: np.ndarray,
    texel: np.ndarray,
) -> None:
    """Fill ``rgb`` ``(P, 3)`` uint8 and ``semantic`` ``(P,)`` from the cast buffers and the rays ``(dx, dy, dz)``.

    Colour = instance colour x texture x Lambert shading by face orientation x a mild
    fall-off with distance, so one category looks different across instances, faces,
    textures and distances. Two passes (texel of every pixel into the scratch ``texel``
    ``(P,)``, then colours): LLVM vectorises the first; the one-loop form ran 1.6x slower.
    ``inst_texel[n]`` is the offset of instance ``n``'s texture in the flattened ``tiles``.
    """
    scale = TEXTURE_TILE / TEXTURE_TILE_METRES
    mask = TEXTURE_TILE - 1
    for p in range(depth.shape[0]):
        t = depth[p]
        n = inst[p]
        f = face[p]
        px = c0 + t * dx[p]
        py = c1 + t * dy[p]
        pz = c2 + t * dz[p]
        # Texture coordinates: (z, y) on x faces, (x, z) on y faces, (x, y) on z faces.
        u = pz if f < 2 else px
        v = pz if (f < 4) & (f >= 2) else py
        # Shift the phase per instance so two instances of a category differ; the offset
        # keeps coordinates positive, so truncation is a floor.
        a = int((u + 64.0 + 0.37 * n) * scale) & mask
        b = int((v + 64.0 + 0.61 * n) * scale) & mask
        texel[p] = a * TEXTURE_TILE + b
    flat = tiles.ravel()
    for p in range(depth.shape[0]):
        t = depth[p]
        n = inst[p]
        pat = flat[inst_texel[n] + texel[p]]
        k = face_light[face[p]] * (0.82 + 0.36 * pat) * (1.0 - 0.03 * t if t < 10.0 else 0.7)
        for c in range(3):
            val = inst_color[n, c] * k
            rgb[p, c] = np.uint8(255.0 if val > 255.0 else val)
        semantic[p] = inst_label[n]


@njit(cache=True, fastmath=True)
def render_views(
    cams: np.ndarray,
    slots: np.ndarray,
    tables: np.ndarray,
    rotations: np.ndarray,
    focal: float,
    width: int,
    bounds: np.ndarray,
    ceiling: float,
    boxes: np.ndarray,
    box_inst: np.ndarray,
    others: np.ndarray,
    others_inst: np.ndarray,
    skip: np.ndarray,
    inst_color: np.ndarray,
    inst_texel: np.ndarray,
    inst_label: np.ndarray,
    tiles: np.ndarray,
    face_light: np.ndarray,
    bases: np.ndarray,
    fresh: np.ndarray,
    base_has_rgb: np.ndarray,
    base_depth: np.ndarray,
    base_inst: np.ndarray,
    base_face: np.ndarray,
    base_semantic: np.ndarray,
    base_rgb: np.ndarray,
    in_place: bool,
    want_rgb: bool,
    depth: np.ndarray,
    inst: np.ndarray,
    face: np.ndarray,
    semantic: np.ndarray,
    rgb: np.ndarray,
) -> None:
    """Draw ``V`` views: shell and scene boxes (the *base*), then the bodies ``others`` ``(A, 6)`` but ``skip[v]``.

    ``cams`` ``(V, 3)``; view ``v`` looks along orientation ``slots[v]``: ``tables[slots[v]]``
    ``(2, 3, P)`` holds its ray directions and their inverses, ``rotations[slots[v]]`` its
    rotation. With ``in_place`` the ``base_*`` arrays *are* the outputs (``bases[v] == v``,
    all fresh): each view is cast, bodies included, then shaded or labelled.

    Otherwise bases (shell and scene boxes, no bodies) live in ``base_*[bases[v]]``
    ``(S, P)``: drawn there when ``fresh[v]``, else reused, and shaded once colour is wanted
    (``base_has_rgb`` records it). Each base is copied to ``depth``, ``inst``, ``face``,
    ``semantic`` ``(V, P)`` and ``rgb`` ``(V, P, 3)``, the bodies are drawn on top and the
    pixels they won are shaded again. Shading is a per-pixel function of the cast buffers,
    so the outputs equal those of the in-place order.
    """
    P = depth.shape[1]
    texel = np.empty(P, dtype=np.int32)
    corners = np.empty((8, 3))
    for v in range(cams.shape[0]):
        cam, rotation = cams[v], rotations[slots[v]]
        dirs, inv_dirs = tables[slots[v], 0], tables[slots[v], 1]
        dx, dy, dz = dirs[0], dirs[1], dirs[2]
        b = bases[v]
        d, n, f, s = base_depth[b], base_inst[b], base_face[b], base_semantic[b]
        if fresh[v]:
            _cast_shell(cam[0], cam[1], cam[2], dirs, bounds, ceiling, d, n, f)
            for k in range(boxes.shape[0]):
                _cast_box(cam, rotation, focal, width, inv_dirs, boxes[k], box_inst[k], d, n, f, corners)
            if in_place:
                for k in range(others.shape[0]):
                    if k != skip[v]:
                        _cast_box(cam, rotation, focal, width, inv_dirs, others[k], others_inst[k], d, n, f, corners)
            if not want_rgb:
                _label(n, inst_label, s)
            base_has_rgb[b] = False
        if want_rgb and not base_has_rgb[b]:
            _shade(
                cam[0],
                cam[1],
                cam[2],
                dx,
                dy,
                dz,
                d,
                n,
                f,
                inst_color,
                inst_texel,
                inst_label,
                tiles,
                face_light,
                base_rgb[b],
                s,
                texel,
            )
            base_has_rgb[b] = True
        if in_place:
            continue
        _copy(depth[v], d)
        _copy(inst[v], n)
        _copy(face[v], f)
        _copy(semantic[v], s)
        if want_rgb:
            _copy(rgb[v].reshape(-1), base_rgb[b].reshape(-1))
        d, n, f, s = depth[v], inst[v], face[v], semantic[v]
        for k in range(others.shape[0]):
            if k == skip[v]:
                continue
            i0, i1, j0, j1 = _cast_box(
                cam, rotation, focal, width, inv_dirs, others[k], others_inst[k], d, n, f, corners
            )
            for i in range(i0, i1 + 1):
                # Draw again the pixels of this row that show the body: from its first to its last.
                row = n[i * width + j0 : i * width + j1 + 1]
                first, last = P, -1
                for q in range(row.shape[0]):
                    mine = row[q] == others_inst[k]
                    first = min(first, q if mine else P)
                    last = max(last, q if mine else -1)
                if last < 0:
                    continue
                lo, hi = i * width + j0 + first, i * width + j0 + last + 1
                if want_rgb:
                    _shade(
                        cam[0],
                        cam[1],
                        cam[2],
                        dx[lo:hi],
                        dy[lo:hi],
                        dz[lo:hi],
                        d[lo:hi],
                        n[lo:hi],
                        f[lo:hi],
                        inst_color,
                        inst_texel,
                        inst_label,
                        tiles,
                        face_light,
                        rgb[v, lo:hi],
                        s[lo:hi],
                        texel,
                    )
                else:
                    _label(n[lo:hi], inst_label, s[lo:hi])


@njit(cache=True)
def _label(inst: np.ndarray, inst_label: np.ndarray, semantic: np.ndarray) -> None:
    """Semantic label of every pixel from its instance id."""
    for p in range(inst.shape[0]):
        semantic[p] = inst_label[inst[p]]


@njit(cache=True)
def _copy(dst: np.ndarray, src: np.ndarray) -> None:
    """``dst[:] = src`` for 1-D arrays as a plain loop (numba's slice assignment is several times slower)."""
    for p in range(dst.shape[0]):
        dst[p] = src[p]
