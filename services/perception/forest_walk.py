"""The decision forest's lock-step walk, compiled (numba) and in numpy: the same probabilities,
bit for bit.

Both walk every (tree, pixel) pair one level at a time, a leaf looping to itself, and sum the
trees' leaf probabilities in tree order as float32. numpy pays for each level with four whole
temporaries (node records, tested values, comparison, next nodes); the compiled loop makes one
pass per level over the walkers with none: 0.58 of numpy's time over the shipped forests' calls
on seed 5001 (docs/perception.md, "The compiled forest walk and feature probes"). A walk per
(tree, pixel) that stops at its leaf measured slower than numpy's (1.3x its time): its loads
wait on one another, where a level of the lock step issues them all at once.

The numpy walk is the reference, and what runs where numba cannot be imported (jit).
"""

from __future__ import annotations

import numpy as np

from .jit import compiled


def walk_numpy(
    nodes: np.ndarray, roots: np.ndarray, leaf_prob: np.ndarray, x: np.ndarray, depth: int
) -> np.ndarray:
    """(N, C) float32 sums over the trees of the leaf probabilities that rows x (N, F float32)
    reach. nodes (M, 4) int32: tested column, the threshold's float32 bits, the child when the
    test holds and when it fails (a leaf is both its own children); roots (T,) the first node
    of each tree; leaf_prob (M, C) float32; depth: the deepest tree's depth."""
    n, n_feat = x.shape
    flat = np.ascontiguousarray(x, np.float32).ravel()
    # One walker per (tree, pixel): slot j of tree t is pixel j, so the walk needs no
    # bookkeeping of who is still walking (leaves loop to themselves) and no copies per tree.
    node = np.repeat(roots, n)
    index = np.int32 if n * n_feat < 2**31 else np.intp
    row = np.tile(np.arange(n, dtype=index) * n_feat, len(roots))
    for _ in range(depth):
        # One gather of each walker's whole node (test and both children in 16 bytes), then
        # one of the value it tests: the walk waits on memory, and this reads one cache line
        # a node where separate arrays read three. Every index is in range by construction;
        # take's "wrap" mode skips the bounds check of its default mode.
        rec = nodes.take(node, axis=0, mode="wrap")
        held = flat.take(row + rec[:, 0], mode="wrap") <= rec[:, 1].view(np.float32)
        node = np.where(held, rec[:, 2], rec[:, 3])
    # Trees summed in order, as float32: the same sums, bit for bit, as one tree at a time.
    out = np.zeros((n, leaf_prob.shape[1]), np.float32)
    leaves = leaf_prob.take(node, axis=0, mode="wrap").reshape(len(roots), n, -1)
    for t in range(len(roots)):
        out += leaves[t]
    return out


@compiled
def _walk_compiled(nodes, thresholds, roots, leaf_prob, x, depth, out):  # pragma: no cover
    # Compiled (coverage does not see inside); the same steps as walk_numpy.
    n = x.shape[0]
    n_trees = len(roots)
    node = np.empty(n * n_trees, np.int32)
    for t in range(n_trees):
        for i in range(n):
            node[t * n + i] = roots[t]
    for _ in range(depth):
        for t in range(n_trees):
            for i in range(n):
                j = t * n + i
                k = node[j]
                node[j] = nodes[k, 2] if x[i, nodes[k, 0]] <= thresholds[k] else nodes[k, 3]
    for t in range(n_trees):
        for i in range(n):
            k = node[t * n + i]
            for c in range(out.shape[1]):
                out[i, c] += leaf_prob[k, c]


def walk(
    nodes: np.ndarray,
    thresholds: np.ndarray,
    roots: np.ndarray,
    leaf_prob: np.ndarray,
    x: np.ndarray,
    depth: int,
) -> np.ndarray:
    """walk_numpy's sums, compiled where numba is there; thresholds (M,) float32: the same as
    nodes[:, 1]'s bits."""
    if _walk_compiled is None:
        return walk_numpy(nodes, roots, leaf_prob, x, depth)
    out = np.zeros((len(x), leaf_prob.shape[1]), np.float32)
    _walk_compiled(
        nodes, thresholds, roots, leaf_prob, np.ascontiguousarray(x, np.float32), depth, out
    )
    return out
