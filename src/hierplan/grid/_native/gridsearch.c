/*
 * Native hot loops of hierplan.grid's A*, LPA* and D* Lite (C99, libc/libm only).
 *
 * The kernels work on the flat arrays of hierplan.grid.graph.GridGraph: nodes are numbered
 * row-major on the grid padded with a ring of blocked cells, mask[n] has bit k set when move
 * k (offset off[k], cost cost[k]) is legal from n, and htable[dx * hcols + dy] is the
 * heuristic (cells) for a coordinate difference (dx, dy). Because the padding ring has mask 0
 * and no move leads into it, no bounds test is needed.
 *
 * Every decision mirrors hierplan/grid/search.py step for step, so both backends return the
 * same lengths AND the same expansion counts:
 *   - A*: open list ordered by (f, h, node); the goal is not counted as an expansion; a
 *     strictly smaller g for a closed node (possible only by rounding) updates g and the
 *     parent but does not reopen the node (the Python version pushes an entry it then skips).
 *   - LPA* / D* Lite: two open lists, underconsistent vertices ordered by (k1, k2, node) and
 *     overconsistent ones by (k1, -k2, node); the smaller k1 of the two tops goes first (the
 *     underconsistent one when within 1e-7); stop when the target is consistent, no
 *     underconsistent k1 is <= g(target) + km + 1e-7 and no overconsistent k1 is below
 *     g(target) + km - 1e-7 (see search.py's LPAStar); a vertex whose key grew (the robot
 *     moved) is re-keyed.
 * The Python versions use heapq with lazy deletion; here the open lists are indexed binary
 * heaps (pos[n] = slot or -1) with in-place key updates and removals. Both always process the
 * smallest live (key, node), so the order of expansions is the same.
 * All floating-point expressions are evaluated in the same order as in Python (no -ffast-math).
 */
#include <math.h>
#include <stdint.h>

#define GS_ABI_VERSION 4
#define GS_EPS 1e-7

typedef struct {
    int32_t n;              /* nodes (padded cells) */
    int32_t stride;         /* padded width */
    int32_t hcols;          /* second dimension of htable (padded height) */
    int32_t nd;             /* number of moves: 4 or 8 */
    const int32_t *off;     /* [nd] node offset of move k */
    const double *cost;     /* [nd] cost of move k (cells) */
    const uint8_t *mask;    /* [n] legal-move bits */
    const double *htable;   /* [stride * hcols] heuristic by (|dx|, |dy|) */
} gs_graph;

typedef struct {
    double *g;              /* [n] */
    double *rhs;            /* [n] */
    double *k1;             /* [n] first key part of open vertices */
    double *k2;             /* [n] second key part */
    int32_t *heap_u;        /* [n] underconsistent open vertices, ordered by (k1, k2, node) */
    int32_t *heap_o;        /* [n] overconsistent open vertices, ordered by (k1, -k2, node) */
    int32_t *pos;           /* [n] slot in the heap of its class, -1 when not open */
    uint8_t *cls;           /* [n] 0 not open, 1 underconsistent, 2 overconsistent */
    int32_t len_u;
    int32_t len_o;
    int32_t source;
    int32_t target;
    double km;              /* D* Lite key modifier (0 for LPA*) */
    int64_t expansions;     /* total over every compute */
} gs_lpa;

int gs_abi_version(void) { return GS_ABI_VERSION; }

static inline double heur(const gs_graph *G, int32_t u, int32_t tx, int32_t ty) {
    int32_t dx = u % G->stride - tx, dy = u / G->stride - ty;
    if (dx < 0) dx = -dx;
    if (dy < 0) dy = -dy;
    return G->htable[(int64_t)dx * G->hcols + dy];
}

/* ---------------------------------------------------------------- indexed heap ---------- */

typedef struct {
    const double *a;   /* primary key */
    const double *b;   /* secondary key */
    int32_t *heap;
    int32_t *pos;
    int32_t len;
    int32_t desc;      /* 1: the secondary key orders descending */
} iheap;

static inline int less(const iheap *H, int32_t u, int32_t v) {
    double au = H->a[u], av = H->a[v];
    if (au < av) return 1;
    if (au > av) return 0;
    double bu = H->b[u], bv = H->b[v];
    if (H->desc) {
        double tmp = bu;
        bu = bv;
        bv = tmp;
    }
    if (bu < bv) return 1;
    if (bu > bv) return 0;
    return u < v;
}

static void sift_up(iheap *H, int32_t i) {
    int32_t u = H->heap[i];
    while (i > 0) {
        int32_t p = (i - 1) >> 1;
        int32_t w = H->heap[p];
        if (!less(H, u, w)) break;
        H->heap[i] = w;
        H->pos[w] = i;
        i = p;
    }
    H->heap[i] = u;
    H->pos[u] = i;
}

static void sift_down(iheap *H, int32_t i) {
    int32_t u = H->heap[i];
    int32_t len = H->len;
    for (;;) {
        int32_t c = 2 * i + 1;
        if (c >= len) break;
        if (c + 1 < len && less(H, H->heap[c + 1], H->heap[c])) c++;
        int32_t w = H->heap[c];
        if (!less(H, w, u)) break;
        H->heap[i] = w;
        H->pos[w] = i;
        i = c;
    }
    H->heap[i] = u;
    H->pos[u] = i;
}

/* Insert u, or restore the order after its key changed (either direction). */
static void heap_put(iheap *H, int32_t u) {
    int32_t i = H->pos[u];
    if (i < 0) {
        i = H->len++;
        H->heap[i] = u;
        H->pos[u] = i;
        sift_up(H, i);
    } else {
        sift_up(H, i);
        sift_down(H, H->pos[u]);
    }
}

static void heap_remove(iheap *H, int32_t u) {
    int32_t i = H->pos[u];
    if (i < 0) return;
    H->pos[u] = -1;
    int32_t last = H->heap[--H->len];
    if (i == H->len) return;
    H->heap[i] = last;
    H->pos[last] = i;
    sift_up(H, i);
    sift_down(H, H->pos[last]);
}

static void heapify(iheap *H) {
    for (int32_t i = 0; i < H->len; i++) H->pos[H->heap[i]] = i;
    for (int32_t i = H->len / 2 - 1; i >= 0; i--) sift_down(H, i);
}

/* ---------------------------------------------------------------- A* -------------------- */

/*
 * Scratch memory of A*, owned by the caller and reused across searches of one graph: a node
 * whose seen[v] differs from the search id has g = inf and is neither open nor closed, so a
 * search costs nothing for the nodes it never touches (no O(n) initialisation).
 */
typedef struct {
    double f, h;
    int32_t v;
    int32_t _pad;
} gs_entry;

typedef struct {
    double *g;          /* [n] */
    int32_t *parent;    /* [n] */
    int32_t *pos;       /* [n] heap slot when open, -1 when closed */
    uint32_t *seen;     /* [n] search id of the last search that reached the node */
    gs_entry *heap;     /* [n] open list with the keys inline (cache friendly) */
    uint32_t sid;       /* id of the last search */
    int32_t _pad;
} gs_astar_scratch;

static inline int eless(const gs_entry *a, const gs_entry *b) {
    if (a->f < b->f) return 1;
    if (a->f > b->f) return 0;
    if (a->h < b->h) return 1;
    if (a->h > b->h) return 0;
    return a->v < b->v;
}

static void e_up(gs_entry *heap, int32_t *pos, int32_t i) {
    gs_entry e = heap[i];
    while (i > 0) {
        int32_t p = (i - 1) >> 1;
        if (!eless(&e, &heap[p])) break;
        heap[i] = heap[p];
        pos[heap[i].v] = i;
        i = p;
    }
    heap[i] = e;
    pos[e.v] = i;
}

static void e_down(gs_entry *heap, int32_t *pos, int32_t len, int32_t i) {
    gs_entry e = heap[i];
    for (;;) {
        int32_t c = 2 * i + 1;
        if (c >= len) break;
        if (c + 1 < len && eless(&heap[c + 1], &heap[c])) c++;
        if (!eless(&heap[c], &e)) break;
        heap[i] = heap[c];
        pos[heap[i].v] = i;
        i = c;
    }
    heap[i] = e;
    pos[e.v] = i;
}

/*
 * A* from s to t. Writes the node path (s first) to path_out (capacity n) and its length to
 * *path_len, the cost (cells) to *length and the expansions to *expansions.
 * Returns 1 when a path was found, 0 when none exists. Not reentrant for one scratch.
 */
int gs_astar(const gs_graph *G, gs_astar_scratch *S, int32_t s, int32_t t, int32_t *path_out,
             int32_t *path_len, double *length, int64_t *expansions) {
    const int32_t n = G->n, nd = G->nd, stride = G->stride;
    const int32_t tx = t % stride, ty = t / stride;
    double *g = S->g;
    int32_t *parent = S->parent, *pos = S->pos;
    uint32_t *seen = S->seen;
    gs_entry *heap = S->heap;
    const uint8_t *mask = G->mask;
    int32_t off[8];
    double cost[8];
    for (int32_t k = 0; k < nd; k++) {
        off[k] = G->off[k];
        cost[k] = G->cost[k];
    }
    if (++S->sid == 0) { /* the ids wrapped round: forget every earlier search */
        for (int32_t i = 0; i < n; i++) seen[i] = 0;
        S->sid = 1;
    }
    const uint32_t sid = S->sid;
    int found = 0;
    int64_t exp = 0;
    int32_t len = 0;
    *path_len = 0;
    *length = INFINITY;
    seen[s] = sid;
    g[s] = 0.0;
    parent[s] = -1;
    heap[0].h = heur(G, s, tx, ty);
    heap[0].f = heap[0].h;
    heap[0].v = s;
    pos[s] = 0;
    len = 1;
    while (len > 0) {
        const int32_t u = heap[0].v;
        if (u == t) {
            found = 1;
            break;
        }
        /* pop: close u */
        pos[u] = -1;
        if (--len > 0) {
            heap[0] = heap[len];
            e_down(heap, pos, len, 0);
        }
        exp++;
        const double gu = g[u];
        const unsigned m = mask[u];
        for (int32_t k = 0; k < nd; k++) {
            if (!((m >> k) & 1u)) continue;
            const int32_t v = u + off[k];
            const double gv = gu + cost[k];
            if (seen[v] != sid) {
                seen[v] = sid;
                g[v] = gv;
                parent[v] = u;
                const double hv = heur(G, v, tx, ty);
                int32_t i = len++;
                heap[i].f = gv + hv;
                heap[i].h = hv;
                heap[i].v = v;
                e_up(heap, pos, i);
            } else if (gv < g[v]) {
                g[v] = gv;
                parent[v] = u;
                int32_t i = pos[v];
                if (i >= 0) { /* open: decrease its key (h is unchanged) */
                    heap[i].f = gv + heap[i].h;
                    e_up(heap, pos, i);
                }
                /* closed (only by rounding): keep it closed, as the Python version does */
            }
        }
    }
    if (found) {
        int32_t np = 0;
        for (int32_t v = t; v != -1 && np < n; v = parent[v]) path_out[np++] = v;
        for (int32_t i = 0, j = np - 1; i < j; i++, j--) {
            int32_t tmp = path_out[i];
            path_out[i] = path_out[j];
            path_out[j] = tmp;
        }
        *path_len = np;
        *length = g[t];
    }
    *expansions = exp;
    return found;
}

/* ---------------------------------------------------------------- LPA* / D* Lite -------- */

static inline iheap lpa_under(gs_lpa *L) {
    iheap H = {L->k1, L->k2, L->heap_u, L->pos, L->len_u, 0};
    return H;
}

static inline iheap lpa_over(gs_lpa *L) {
    iheap H = {L->k1, L->k2, L->heap_o, L->pos, L->len_o, 1};
    return H;
}

static inline double min_succ(const gs_graph *G, const double *g, int32_t v) {
    double best = INFINITY;
    unsigned m = G->mask[v];
    for (int32_t k = 0; k < G->nd; k++) {
        if (!((m >> k) & 1u)) continue;
        double x = g[v + G->off[k]] + G->cost[k];
        if (x < best) best = x;
    }
    return best;
}

/*
 * Open v with its current key in the heap of its class (1: underconsistent, 2:
 * overconsistent) when inconsistent, else close it. H[1], H[2] are the two heaps.
 */
static inline void update_vertex(const gs_graph *G, gs_lpa *L, iheap *H[3], int32_t v,
                                 int32_t tx, int32_t ty) {
    double gv = L->g[v], rv = L->rhs[v];
    uint8_t old = L->cls[v];
    if (gv != rv) {
        double mv = gv < rv ? gv : rv;
        uint8_t c = gv < rv ? 1 : 2;
        if (old && old != c) heap_remove(H[old], v);
        L->k1[v] = mv + heur(G, v, tx, ty) + L->km;
        L->k2[v] = mv;
        L->cls[v] = c;
        heap_put(H[c], v);
    } else if (old) {
        heap_remove(H[old], v);
        L->cls[v] = 0;
    }
}

/* Repair the given vertices (moves changed): rhs recomputed except at the source, re-keyed. */
void gs_lpa_update_nodes(const gs_graph *G, gs_lpa *L, const int32_t *nodes, int32_t count) {
    iheap U = lpa_under(L), O = lpa_over(L);
    iheap *H[3] = {0, &U, &O};
    const int32_t tx = L->target % G->stride, ty = L->target / G->stride;
    for (int32_t i = 0; i < count; i++) {
        int32_t u = nodes[i];
        if (u != L->source) L->rhs[u] = min_succ(G, L->g, u);
        update_vertex(G, L, H, u, tx, ty);
    }
    L->len_u = U.len;
    L->len_o = O.len;
}

static void rekey_heap(const gs_graph *G, gs_lpa *L, iheap *H) {
    const int32_t tx = L->target % G->stride, ty = L->target / G->stride;
    for (int32_t i = 0; i < H->len; i++) {
        int32_t u = H->heap[i];
        double gu = L->g[u], ru = L->rhs[u];
        double mu = gu < ru ? gu : ru;
        L->k1[u] = mu + heur(G, u, tx, ty) + L->km;
        L->k2[u] = mu;
    }
    heapify(H);
}

/* Recompute the key of every open vertex for the current target and km; rebuild the heaps. */
void gs_lpa_rekey(const gs_graph *G, gs_lpa *L) {
    iheap U = lpa_under(L), O = lpa_over(L);
    rekey_heap(G, L, &U);
    rekey_heap(G, L, &O);
}

/*
 * Expand inconsistent vertices until the target's cost is exact; returns the expansions.
 * Stop when the target is consistent, no underconsistent key is <= g(t) + km (+ eps) and no
 * overconsistent key is < g(t) + km (- eps); pick the smaller k1 of the two heap tops, the
 * underconsistent one on a tie (see search.py's LPAStar for why this is exact).
 */
int64_t gs_lpa_compute(const gs_graph *G, gs_lpa *L) {
    iheap U = lpa_under(L), O = lpa_over(L);
    iheap *H[3] = {0, &U, &O};
    double *g = L->g, *rhs = L->rhs, *K1 = L->k1;
    uint8_t *cls = L->cls;
    const int32_t t = L->target, src = L->source, nd = G->nd;
    const int32_t tx = t % G->stride, ty = t / G->stride;
    const double km = L->km;
    int64_t exp = 0;
    for (;;) {
        double gt = g[t];
        if (gt == rhs[t] && (U.len == 0 || K1[U.heap[0]] > gt + km + GS_EPS) &&
            (O.len == 0 || K1[O.heap[0]] >= gt + km - GS_EPS))
            break;
        iheap *P;
        if (U.len > 0 && (O.len == 0 || K1[U.heap[0]] <= K1[O.heap[0]] + GS_EPS))
            P = &U;
        else if (O.len > 0)
            P = &O;
        else
            break;
        int32_t u = P->heap[0];
        double k1 = K1[u];
        double gu = g[u], ru = rhs[u];
        double mu = gu < ru ? gu : ru;
        double n1 = mu + heur(G, u, tx, ty) + km;
        if (k1 < n1) {
            K1[u] = n1; /* the key grew (D* Lite: the robot moved): re-queue */
            sift_down(P, 0);
            continue;
        }
        exp++;
        heap_remove(P, u);
        cls[u] = 0;
        unsigned m = G->mask[u];
        if (gu > ru) { /* overconsistent: settle g and relax the neighbours */
            g[u] = ru;
            for (int32_t k = 0; k < nd; k++) {
                if (!((m >> k) & 1u)) continue;
                int32_t v = u + G->off[k];
                double nv = ru + G->cost[k];
                if (nv < rhs[v]) {
                    rhs[v] = nv;
                    update_vertex(G, L, H, v, tx, ty);
                }
            }
        } else { /* underconsistent: forget g and repair every vertex that relied on it */
            g[u] = INFINITY;
            for (int32_t k = -1; k < nd; k++) {
                int32_t v;
                double c;
                if (k < 0) {
                    v = u;
                    c = 0.0;
                } else {
                    if (!((m >> k) & 1u)) continue;
                    v = u + G->off[k];
                    c = G->cost[k];
                }
                if (v != src && (v == u || rhs[v] == c + gu)) rhs[v] = min_succ(G, g, v);
                update_vertex(G, L, H, v, tx, ty);
            }
        }
    }
    L->len_u = U.len;
    L->len_o = O.len;
    L->expansions += exp;
    return exp;
}

/* Neighbour of u with the smallest cost + g (first in move order on ties), or -1. */
int32_t gs_next_node(const gs_graph *G, const double *g, int32_t u) {
    double best = INFINITY;
    int32_t arg = -1;
    unsigned m = G->mask[u];
    for (int32_t k = 0; k < G->nd; k++) {
        if (!((m >> k) & 1u)) continue;
        int32_t v = u + G->off[k];
        double x = g[v] + G->cost[k];
        if (x < best) {
            best = x;
            arg = v;
        }
    }
    return arg;
}

/*
 * Nodes from the target to the source following the g values, written to out (capacity cap).
 * Returns the number of nodes, or -1 when there is no path (or it would exceed cap).
 */
int32_t gs_lpa_path(const gs_graph *G, const gs_lpa *L, int32_t *out, int32_t cap) {
    int32_t u = L->target;
    if (L->g[u] == INFINITY || cap < 1) return -1;
    int32_t len = 0;
    out[len++] = u;
    while (u != L->source) {
        int32_t v = gs_next_node(G, L->g, u);
        if (v < 0 || len >= cap) return -1;
        u = v;
        out[len++] = u;
    }
    return len;
}

/*
 * One replanning step in one call (the per-call cost of ctypes dominates small searches):
 * move the target to `target` (D* Lite when uses_km: km += h(old, new); LPA*: re-key the
 * open lists), repair `count` changed vertices, compute, and write the path (target first)
 * to out. Returns the path's node count, or -1 when there is no path. *expansions gets the
 * expansions of this compute.
 */
int32_t gs_lpa_replan(const gs_graph *G, gs_lpa *L, int32_t target, int32_t uses_km,
                      const int32_t *nodes, int32_t count, int32_t *out, int32_t cap,
                      int64_t *expansions) {
    if (target != L->target) {
        if (uses_km) {
            L->km = L->km + heur(G, L->target, target % G->stride, target / G->stride);
            L->target = target;
        } else {
            L->target = target;
            gs_lpa_rekey(G, L);
        }
    }
    if (count > 0) gs_lpa_update_nodes(G, L, nodes, count);
    *expansions = gs_lpa_compute(G, L);
    return gs_lpa_path(G, L, out, cap);
}
