/* Native kernels of hierplan.planning, loaded with ctypes by hierplan/planning/native.py.
 *
 * hp_inflated_sets: the inflated convex feasible sets of feasible.py (feasible_sets_inflated),
 * decision for decision: the same splits near obstacles, the same nearest-first cutting with
 * one supporting line per grown obstacle reaching into the region, the same thin-strip halving
 * and the same overlap check. Only the arithmetic runs here instead of in numpy (whose per-call
 * overhead on arrays of a dozen vertices dominated the planner's time).
 *
 * Built by scripts/setup.sh as ISO C99 (no floating-point contraction), cc -O2.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define HP_ABI_VERSION 3

int hp_abi_version(void) { return HP_ABI_VERSION; }

/* Return codes of hp_inflated_sets. */
#define HP_OK 0
#define HP_ENTERS 1      /* a path part enters grown obstacle err_i */
#define HP_NO_LINE 2     /* no separating line between a part and obstacle err_i */
#define HP_DEGENERATE 3  /* the set of a part degenerated */
#define HP_OVERLAP 4     /* sets err_i and err_i + 1 overlap too little */
#define HP_CAPACITY -1   /* output buffers too small: err_i sets, err_j vertices needed */
#define HP_NOMEM -2

typedef struct {
  double x, y;
} vec;

static vec v_sub(vec a, vec b) { vec r = {a.x - b.x, a.y - b.y}; return r; }
static double v_dot(vec a, vec b) { return a.x * b.x + a.y * b.y; }

/* Nearest point to p on segment s0 -> s1 (feasible.py _point_segments). */
static vec point_segment(vec p, vec s0, vec s1) {
  vec d = v_sub(s1, s0);
  double dd = d.x * d.x + d.y * d.y;
  double t = ((p.x - s0.x) * d.x + (p.y - s0.y) * d.y) / (dd > 0.0 ? dd : 1.0);
  if (t < 0.0) t = 0.0;
  if (t > 1.0) t = 1.0;
  vec r = {s0.x + t * d.x, s0.y + t * d.y};
  return r;
}

/* Unit outward normals of the non-degenerate edges of the ccw polygon p (k vertices); returns
 * how many (feasible.py _normals). */
static int normals(const vec *p, int k, vec *out) {
  int m = 0;
  for (int i = 0; i < k; i++) {
    vec q = p[i + 1 < k ? i + 1 : 0];
    double ex = q.x - p[i].x, ey = q.y - p[i].y;
    double ln = hypot(ex, ey);
    if (ln > 0.0) {
      out[m].x = ey / ln;
      out[m].y = -ex / ln;
      m++;
    }
  }
  return m;
}

static void project(const vec *p, int k, vec n, double *lo, double *hi) {
  double a = INFINITY, b = -INFINITY;
  for (int i = 0; i < k; i++) {
    double s = n.x * p[i].x + n.y * p[i].y;
    if (s < a) a = s;
    if (s > b) b = s;
  }
  *lo = a;
  *hi = b;
}

/* Whether convex p and q have disjoint interiors (a separating axis among their edge normals,
 * overlap up to tol allowed) (feasible.py _disjoint). */
static int disjoint(const vec *p, int kp, const vec *np_, int mp, const vec *q, int kq,
                    const vec *nq, int mq, double tol) {
  for (int s = 0; s < 2; s++) {
    const vec *nn = s == 0 ? np_ : nq;
    int m = s == 0 ? mp : mq;
    for (int i = 0; i < m; i++) {
      double plo, phi, qlo, qhi;
      project(p, kp, nn[i], &plo, &phi);
      project(q, kq, nn[i], &qlo, &qhi);
      if (phi <= qlo + tol || qhi <= plo + tol) return 1;
    }
  }
  return 0;
}

/* Mutually nearest points on segment a b and the boundary of convex V (feasible.py _nearest). */
static double nearest(vec a, vec b, const vec *V, int k, vec *ps, vec *po) {
  double da = INFINITY, db = INFINITY, dv = INFINITY;
  vec qa = a, qb = b, qv = a, vv = a;
  for (int i = 0; i < k; i++) {
    vec w = V[i + 1 < k ? i + 1 : 0];
    vec q = point_segment(a, V[i], w);
    double d = hypot(q.x - a.x, q.y - a.y);
    if (d < da) { da = d; qa = q; }
    q = point_segment(b, V[i], w);
    d = hypot(q.x - b.x, q.y - b.y);
    if (d < db) { db = d; qb = q; }
    q = point_segment(V[i], a, b);
    d = hypot(q.x - V[i].x, q.y - V[i].y);
    if (d < dv) { dv = d; qv = q; vv = V[i]; }
  }
  double best = da < db ? da : db;
  if (dv < best) best = dv;
  if (best == da) { *ps = a; *po = qa; return da; }
  if (best == db) { *ps = b; *po = qb; return db; }
  *ps = qv;
  *po = vv;
  return dv;
}

/* The line through q touching V, turned furthest from the segment (feasible.py _touching_line);
 * returns 0 when the segment enters V. scratch: 2k vecs. */
static int touching_line(vec a, vec b, const vec *V0, int k0, vec q, double tol, vec *scratch,
                         vec *out) {
  vec *V = scratch, *N = scratch + k0;
  int k = 0, non = 0;
  vec sum = {0.0, 0.0};
  vec *on = N; /* the normals at q, compacted */
  for (int i = 0; i < k0; i++) {
    vec w = V0[i + 1 < k0 ? i + 1 : 0];
    double ex = w.x - V0[i].x, ey = w.y - V0[i].y;
    double ln = hypot(ex, ey);
    if (!(ln > 0.0)) continue;
    V[k++] = V0[i];
    vec e1 = {V0[i].x + ex, V0[i].y + ey};
    vec p = point_segment(q, V0[i], e1);
    if (hypot(p.x - q.x, p.y - q.y) <= tol) {
      on[non].x = -ey / ln;
      on[non].y = ex / ln;
      non++;
    }
  }
  if (non == 0) return 0;
  for (int i = 0; i < non; i++) {
    sum.x += on[i].x;
    sum.y += on[i].y;
  }
  vec d = v_sub(b, a);
  double dn = hypot(d.x, d.y);
  int nc = non + 1 + (dn > 0.0 ? 2 : 0);
  int found = 0;
  double best_val = -INFINITY;
  for (int c = 0; c < nc; c++) {
    vec n;
    if (c < non) n = on[c];
    else if (c == non) n = sum;
    else {
      vec perp = {-d.y / dn, d.x / dn};
      n = c == non + 1 ? perp : (vec){-perp.x, -perp.y};
    }
    double nn = hypot(n.x, n.y);
    if (nn == 0.0) continue;
    n.x /= nn;
    n.y /= nn;
    double mn = INFINITY;
    for (int i = 0; i < k; i++) {
      double s = (V[i].x - q.x) * n.x + (V[i].y - q.y) * n.y;
      if (s < mn) mn = s;
    }
    if (mn < -tol) continue;
    double sa = (a.x - q.x) * n.x + (a.y - q.y) * n.y;
    double sb = (b.x - q.x) * n.x + (b.y - q.y) * n.y;
    if ((sa > sb ? sa : sb) > tol) continue;
    double val = -sa - sb;
    if (val > best_val) {
      best_val = val;
      *out = n;
      found = 1;
    }
  }
  return found;
}

static double min_dot(const vec *V, int k, vec n) {
  double m = INFINITY;
  for (int i = 0; i < k; i++) {
    double s = V[i].x * n.x + V[i].y * n.y;
    if (s < m) m = s;
  }
  return m;
}

/* The half-plane n . x <= c holding a b and supporting V (feasible.py _separating_line);
 * returns an HP_ code. nv: V's outward normals (mv of them); scratch: 2k vecs. */
static int separating_line(vec a, vec b, const vec *V, int k, const vec *nv, int mv, double tol,
                           vec *scratch, vec *n_out, double *c_out) {
  vec seg[2] = {a, b};
  vec ns[2];
  int ms = normals(seg, 2, ns);
  if (!disjoint(seg, 2, ns, ms, V, k, nv, mv, tol)) return HP_ENTERS;
  vec ps, po;
  double dist = nearest(a, b, V, k, &ps, &po);
  vec n;
  if (dist > tol) {
    n.x = (po.x - ps.x) / dist;
    n.y = (po.y - ps.y) / dist;
    double best = 2.0 * v_dot(n, po) - v_dot(n, a) - v_dot(n, b);
    for (int j = 0; j < mv; j++) {
      vec m = {-nv[j].x, -nv[j].y};
      double cm = min_dot(V, k, m);
      double da = cm - v_dot(m, a), db = cm - v_dot(m, b);
      if (da >= -tol && db >= -tol && da + db > best) {
        n = m;
        best = da + db;
      }
    }
    *n_out = n;
    *c_out = min_dot(V, k, n);
    return HP_OK;
  }
  if (!touching_line(a, b, V, k, po, tol, scratch, &n)) return HP_ENTERS;
  double c = v_dot(n, po);
  if (min_dot(V, k, n) < c - tol) return HP_NO_LINE;
  *n_out = n;
  *c_out = c;
  return HP_OK;
}

/* poly (k vertices, ccw) cut by n . x <= c into out (room for k + 1); returns the count
 * (feasible.py _clip). */
static int clip(const vec *poly, int k, vec n, double c, vec *out, double *s) {
  int all_in = 1, all_out = 1;
  for (int i = 0; i < k; i++) {
    s[i] = poly[i].x * n.x + poly[i].y * n.y - c;
    if (s[i] <= 0.0) all_out = 0;
    else all_in = 0;
  }
  if (all_in) {
    memmove(out, poly, (size_t)k * sizeof(vec));
    return k;
  }
  if (all_out) return 0;
  int m = 0;
  for (int i = 0; i < k; i++) {
    int j = i + 1 < k ? i + 1 : 0;
    if (s[i] <= 0.0) out[m++] = poly[i];
    if ((s[i] <= 0.0) != (s[j] <= 0.0)) {
      double t = s[i] / (s[i] - s[j]);
      out[m].x = poly[i].x + t * (poly[j].x - poly[i].x);
      out[m].y = poly[i].y + t * (poly[j].y - poly[i].y);
      m++;
    }
  }
  return m;
}

static double cross3(vec o, vec a, vec b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

static int cmp_vec(const void *pa, const void *pb) {
  const vec *a = pa, *b = pb;
  if (a->x < b->x) return -1;
  if (a->x > b->x) return 1;
  if (a->y < b->y) return -1;
  if (a->y > b->y) return 1;
  return 0;
}

/* Convex hull, ccw, collinear points dropped (feasible.py _hull); pts is sorted in place,
 * out needs room for 2k. Returns the count. */
static int hull(vec *pts, int k, vec *out) {
  qsort(pts, (size_t)k, sizeof(vec), cmp_vec);
  int u = 0;
  for (int i = 0; i < k; i++)
    if (u == 0 || cmp_vec(&pts[i], &pts[u - 1]) != 0) pts[u++] = pts[i];
  k = u;
  if (k <= 2) {
    memcpy(out, pts, (size_t)k * sizeof(vec));
    return k;
  }
  int m = 0;
  for (int i = 0; i < k; i++) {
    while (m >= 2 && cross3(out[m - 2], out[m - 1], pts[i]) <= 0.0) m--;
    out[m++] = pts[i];
  }
  int lower = m;
  vec *up = out + lower;
  int mu = 0;
  for (int i = k - 1; i >= 0; i--) {
    while (mu >= 2 && cross3(up[mu - 2], up[mu - 1], pts[i]) <= 0.0) mu--;
    up[mu++] = pts[i];
  }
  /* lower[:-1] + upper[:-1] */
  int n = lower - 1;
  for (int i = 0; i < mu - 1; i++) out[n++] = up[i];
  return n;
}

static double area(const vec *p, int n) {
  double s = 0.0;
  for (int i = 0; i < n; i++) {
    vec q = p[i + 1 < n ? i + 1 : 0];
    s += p[i].x * q.y - q.x * p[i].y;
  }
  return 0.5 * s;
}

typedef struct {
  double key;
  int idx;
} keyed;

static int cmp_keyed(const void *pa, const void *pb) {
  const keyed *a = pa, *b = pb;
  if (a->key < b->key) return -1;
  if (a->key > b->key) return 1;
  return a->idx - b->idx; /* stable */
}

static int cmp_double(const void *pa, const void *pb) {
  double a = *(const double *)pa, b = *(const double *)pb;
  return a < b ? -1 : (a > b ? 1 : 0);
}

typedef struct {
  vec a, b;
  int depth;
} piece;

typedef struct {
  int n_obs;
  const vec *V;        /* all grown vertices */
  const int *off;      /* n_obs + 1 offsets into V */
  vec *N;              /* outward normals, same offsets */
  int *nn;             /* normals per obstacle */
  double *lo_x, *lo_y, *hi_x, *hi_y;
  keyed *order;
  double *bound;
  vec *reg, *reg2, *rn, *scratch;
  double *s;
  int max_k;
} ctx;

static int is_poly(const ctx *c, int i) { return c->off[i + 1] - c->off[i] >= 3; }

/* The region around a b (feasible.py _segment_region): box cut nearest obstacle first. On
 * return c->reg holds *k_out vertices; err_i names the obstacle on an error. */
static int segment_region(ctx *c, vec a, vec b, const vec *box, double tol, int *k_out,
                          int *err_i) {
  double sminx = fmin(a.x, b.x), sminy = fmin(a.y, b.y);
  double smaxx = fmax(a.x, b.x), smaxy = fmax(a.y, b.y);
  for (int i = 0; i < c->n_obs; i++) {
    double gx = fmax(0.0, fmax(c->lo_x[i] - smaxx, sminx - c->hi_x[i]));
    double gy = fmax(0.0, fmax(c->lo_y[i] - smaxy, sminy - c->hi_y[i]));
    c->bound[i] = hypot(gx, gy);
    c->order[i].key = c->bound[i];
    c->order[i].idx = i;
  }
  qsort(c->order, (size_t)c->n_obs, sizeof(keyed), cmp_keyed);
  int k = 4;
  memcpy(c->reg, box, 4 * sizeof(vec));
  int pos = 0;
  while (pos < c->n_obs) {
    double far = 0.0;
    double rlox = INFINITY, rloy = INFINITY, rhix = -INFINITY, rhiy = -INFINITY;
    for (int i = 0; i < k; i++) {
      vec p = point_segment(c->reg[i], a, b);
      double d = hypot(p.x - c->reg[i].x, p.y - c->reg[i].y);
      if (d > far) far = d;
      if (c->reg[i].x < rlox) rlox = c->reg[i].x;
      if (c->reg[i].y < rloy) rloy = c->reg[i].y;
      if (c->reg[i].x > rhix) rhix = c->reg[i].x;
      if (c->reg[i].y > rhiy) rhiy = c->reg[i].y;
    }
    if (k == 0) far = -INFINITY;
    vec *rnv = c->rn;
    int mr = normals(c->reg, k, rnv);
    int cut = 0;
    for (int h = pos; h < c->n_obs; h++) {
      int i = c->order[h].idx;
      if (!(c->bound[i] <= far && c->lo_x[i] < rhix && c->lo_y[i] < rhiy &&
            c->hi_x[i] > rlox && c->hi_y[i] > rloy))
        continue;
      if (!is_poly(c, i)) continue;
      const vec *V = c->V + c->off[i];
      int kv = c->off[i + 1] - c->off[i];
      const vec *nv = c->N + c->off[i];
      if (disjoint(c->reg, k, rnv, mr, V, kv, nv, c->nn[i], 0.0)) continue;
      vec n;
      double cc;
      int rc = separating_line(a, b, V, kv, nv, c->nn[i], tol, c->scratch, &n, &cc);
      if (rc != HP_OK) {
        *err_i = i;
        return rc;
      }
      k = clip(c->reg, k, n, cc, c->reg2, c->s);
      vec *t = c->reg;
      c->reg = c->reg2;
      c->reg2 = t;
      pos = h + 1;
      cut = 1;
      break;
    }
    if (!cut) break;
  }
  *k_out = k;
  return HP_OK;
}

/* Area of the intersection of convex ccw p and q (feasible.py _overlap_area). */
static double overlap_area(const vec *p, int kp, const vec *q, int kq, vec *buf1, vec *buf2,
                           double *s) {
  memcpy(buf1, p, (size_t)kp * sizeof(vec));
  int k = kp;
  for (int i = 0; i < kq; i++) {
    vec w = q[i + 1 < kq ? i + 1 : 0];
    double ex = w.x - q[i].x, ey = w.y - q[i].y;
    double ln = hypot(ex, ey);
    if (ln == 0.0) continue;
    vec n = {ey / ln, -ex / ln};
    k = clip(buf1, k, n, v_dot(n, q[i]), buf2, s);
    vec *t = buf1;
    buf1 = buf2;
    buf2 = t;
    if (k < 3) return 0.0;
  }
  return fabs(area(buf1, k));
}

/* The inflated feasible sets of the polyline wp (n_wp distinct-consecutive points, n_wp >= 2).
 *
 * box: xmin, ymin, xmax, ymax; V/off: n_obs grown obstacles (ccw, convex; fewer than 3 vertices
 * means none). Output: up to max_sets sets with their vertex counts in set_sizes and their
 * vertices (x, y pairs) in out_xy, at most max_verts in all; *n_sets. On an error err_i (and
 * err_xy[0..3] the path part's end points) say where.
 */
int hp_inflated_sets(const double *wp_xy, int n_wp, const double *box_xy, const double *V_xy,
                     const int *off, int n_obs, double min_overlap, double tol, double split_gap,
                     double min_width, int max_sets, int max_verts, int *set_sizes,
                     double *out_xy, double *out_A, double *out_b, int *n_sets, int *err_i,
                     double *err_xy) {
  const vec *wp = (const vec *)wp_xy;
  const vec *V = (const vec *)V_xy;
  int total = off[n_obs];
  int max_k = 0;
  for (int i = 0; i < n_obs; i++)
    if (off[i + 1] - off[i] > max_k) max_k = off[i + 1] - off[i];
  int reg_cap = 4 + n_obs + 8;
  ctx c;
  c.n_obs = n_obs;
  c.V = V;
  c.off = off;
  c.max_k = max_k > reg_cap ? max_k : reg_cap;
  c.N = malloc(((size_t)total + 1) * sizeof(vec));
  c.nn = malloc(((size_t)n_obs + 1) * sizeof(int));
  c.lo_x = malloc(4 * ((size_t)n_obs + 1) * sizeof(double));
  c.order = malloc(((size_t)n_obs + 1) * sizeof(keyed));
  c.bound = malloc(((size_t)n_obs + 1) * sizeof(double));
  c.reg = malloc((size_t)reg_cap * sizeof(vec));
  c.reg2 = malloc((size_t)reg_cap * sizeof(vec));
  c.rn = malloc((size_t)reg_cap * sizeof(vec));
  c.scratch = malloc((size_t)(4 * c.max_k + reg_cap + 8) * sizeof(vec));
  c.s = malloc((size_t)(reg_cap + c.max_k + 8) * sizeof(double));
  double *ts = malloc(((size_t)n_obs + 1) * sizeof(double));
  size_t piece_cap = (size_t)n_wp * 4 + 16;
  piece *todo = malloc(piece_cap * sizeof(piece));
  vec *hbuf = malloc((size_t)(2 * reg_cap + 8) * sizeof(vec));
  vec *hpts = malloc((size_t)(reg_cap + 8) * sizeof(vec));
  int rc = HP_OK;
  if (!c.N || !c.nn || !c.lo_x || !c.order || !c.bound || !c.reg || !c.reg2 || !c.rn || !c.scratch ||
      !c.s || !ts || !todo || !hbuf || !hpts) {
    rc = HP_NOMEM;
    goto done;
  }
  c.lo_y = c.lo_x + (n_obs + 1);
  c.hi_x = c.lo_y + (n_obs + 1);
  c.hi_y = c.hi_x + (n_obs + 1);
  for (int i = 0; i < n_obs; i++) {
    int k = off[i + 1] - off[i];
    if (k >= 3) {
      double lx = INFINITY, ly = INFINITY, hx = -INFINITY, hy = -INFINITY;
      for (int j = off[i]; j < off[i + 1]; j++) {
        lx = fmin(lx, V[j].x);
        ly = fmin(ly, V[j].y);
        hx = fmax(hx, V[j].x);
        hy = fmax(hy, V[j].y);
      }
      c.lo_x[i] = lx;
      c.lo_y[i] = ly;
      c.hi_x[i] = hx;
      c.hi_y[i] = hy;
      c.nn[i] = normals(V + off[i], k, c.N + off[i]);
    } else {
      c.lo_x[i] = c.lo_y[i] = c.hi_x[i] = c.hi_y[i] = INFINITY;
      c.nn[i] = 0;
    }
  }
  vec box[4] = {{box_xy[0], box_xy[1]}, {box_xy[2], box_xy[1]},
                {box_xy[2], box_xy[3]}, {box_xy[0], box_xy[3]}};
  /* The pieces, in path order: the start point alone, then each segment split near obstacles
   * (feasible.py _split_near_obstacles). Stored reversed on the stack afterwards. */
  size_t np_ = 0;
  todo[np_++] = (piece){wp[0], wp[0], 0};
  for (int s = 0; s + 1 < n_wp; s++) {
    vec a = wp[s], b = wp[s + 1];
    double lx = fmin(a.x, b.x) - split_gap, ly = fmin(a.y, b.y) - split_gap;
    double hx = fmax(a.x, b.x) + split_gap, hy = fmax(a.y, b.y) + split_gap;
    vec d = v_sub(b, a);
    double dd = v_dot(d, d);
    int nt = 0;
    for (int i = 0; i < n_obs; i++) {
      if (!(c.lo_x[i] <= hx && c.lo_y[i] <= hy && c.hi_x[i] >= lx && c.hi_y[i] >= ly)) continue;
      if (!is_poly(&c, i)) continue;
      vec ps, po;
      double dist = nearest(a, b, V + off[i], off[i + 1] - off[i], &ps, &po);
      double t = v_dot(v_sub(ps, a), d) / dd;
      if (dist <= split_gap && 0.1 < t && t < 0.9) ts[nt++] = t;
    }
    qsort(ts, (size_t)nt, sizeof(double), cmp_double);
    if (np_ + (size_t)nt + 1 + 64 > piece_cap) {
      piece_cap = 2 * (np_ + (size_t)nt + 64);
      piece *t2 = realloc(todo, piece_cap * sizeof(piece));
      if (!t2) {
        rc = HP_NOMEM;
        goto done;
      }
      todo = t2;
    }
    vec prev = a;
    for (int j = 0; j < nt; j++) {
      vec q = {a.x + ts[j] * d.x, a.y + ts[j] * d.y};
      todo[np_++] = (piece){prev, q, 0};
      prev = q;
    }
    todo[np_++] = (piece){prev, b, 0};
  }
  for (size_t i = 0; i < np_ / 2; i++) {
    piece t = todo[i];
    todo[i] = todo[np_ - 1 - i];
    todo[np_ - 1 - i] = t;
  }
  int ns = 0, nv = 0;
  int over_sets = 0, over_verts = 0;
  while (np_ > 0) {
    piece p = todo[--np_];
    int k, ei = -1;
    rc = segment_region(&c, p.a, p.b, box, tol, &k, &ei);
    if (rc != HP_OK) {
      *err_i = ei;
      err_xy[0] = p.a.x;
      err_xy[1] = p.a.y;
      err_xy[2] = p.b.x;
      err_xy[3] = p.b.y;
      goto done;
    }
    memcpy(hpts, c.reg, (size_t)k * sizeof(vec));
    int hk = hull(hpts, k, hbuf);
    double length = hypot(p.b.x - p.a.x, p.b.y - p.a.y);
    double ar = hk >= 3 ? fabs(area(hbuf, hk)) : 0.0;
    if (p.depth < 3 && length > 0.0 && ar < min_width * length) {
      if (np_ + 2 > piece_cap) {
        piece_cap *= 2;
        piece *t2 = realloc(todo, piece_cap * sizeof(piece));
        if (!t2) {
          rc = HP_NOMEM;
          goto done;
        }
        todo = t2;
      }
      vec m = {0.5 * (p.a.x + p.b.x), 0.5 * (p.a.y + p.b.y)};
      todo[np_++] = (piece){m, p.b, p.depth + 1};
      todo[np_++] = (piece){p.a, m, p.depth + 1};
      continue;
    }
    if (ar <= 0.0) {
      rc = HP_DEGENERATE;
      *err_i = -1;
      err_xy[0] = p.a.x;
      err_xy[1] = p.a.y;
      err_xy[2] = p.b.x;
      err_xy[3] = p.b.y;
      goto done;
    }
    if (ns >= max_sets || nv + hk > max_verts) {
      over_sets = ns + 1;
      over_verts = nv + hk;
      ns++;
      nv += hk;
      continue; /* keep counting what is needed */
    }
    set_sizes[ns++] = hk;
    memcpy(out_xy + 2 * nv, hbuf, (size_t)hk * sizeof(vec));
    /* A x <= b: the unit outward normal of each edge (vertex j to j + 1) and its offset. */
    for (int j = 0; j < hk; j++) {
      vec q = hbuf[j + 1 < hk ? j + 1 : 0];
      double ex = q.x - hbuf[j].x, ey = q.y - hbuf[j].y;
      double ln = hypot(ex, ey);
      double nx = ey / ln, ny = -ex / ln;
      out_A[2 * (nv + j)] = nx;
      out_A[2 * (nv + j) + 1] = ny;
      out_b[nv + j] = nx * hbuf[j].x + ny * hbuf[j].y;
    }
    nv += hk;
  }
  *n_sets = ns;
  if (over_sets || over_verts) {
    *err_i = ns;
    err_xy[0] = (double)nv;
    rc = HP_CAPACITY;
    goto done;
  }
  {
    vec *b1 = c.scratch, *b2 = c.scratch + (c.max_k + reg_cap);
    /* scratch holds 4 max_k + reg_cap + 8 >= 2 (largest set + 1) since sets have at most
     * reg_cap vertices. */
    int o = 0;
    for (int i = 0; i + 1 < ns; i++) {
      const vec *p = (const vec *)(out_xy + 2 * o);
      const vec *q = p + set_sizes[i];
      double ov = overlap_area(p, set_sizes[i], q, set_sizes[i + 1], b1, b2, c.s);
      if (ov < min_overlap) {
        rc = HP_OVERLAP;
        *err_i = i;
        goto done;
      }
      o += set_sizes[i];
    }
  }
done:
  free(c.N);
  free(c.nn);
  free(c.lo_x);
  free(c.order);
  free(c.bound);
  free(c.reg);
  free(c.reg2);
  free(c.rn);
  free(c.scratch);
  free(c.s);
  free(ts);
  free(todo);
  free(hbuf);
  free(hpts);
  return rc;
}

/* -- Funnel search (search.py search_funnel), decision for decision ------------------------ */

typedef struct {
  double x, y, gub;
  int t, parent;
} snode;

typedef struct {
  double f, glb;
  long counter;
  int node;
} hentry;

static int h_less(const hentry *a, const hentry *b) {
  if (a->f != b->f) return a->f < b->f;
  if (a->glb != b->glb) return a->glb < b->glb;
  return a->counter < b->counter;
}

static void h_push(hentry *h, int *n, hentry e) {
  int i = (*n)++;
  h[i] = e;
  while (i > 0) {
    int p = (i - 1) / 2;
    if (!h_less(&h[i], &h[p])) break;
    hentry t = h[i];
    h[i] = h[p];
    h[p] = t;
    i = p;
  }
}

static hentry h_pop(hentry *h, int *n) {
  hentry top = h[0];
  h[0] = h[--(*n)];
  int i = 0;
  for (;;) {
    int l = 2 * i + 1, r = l + 1, m = i;
    if (l < *n && h_less(&h[l], &h[m])) m = l;
    if (r < *n && h_less(&h[r], &h[m])) m = r;
    if (m == i) break;
    hentry t = h[i];
    h[i] = h[m];
    h[m] = t;
    i = m;
  }
  return top;
}

static double area2(vec a, vec b, vec c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

static int v_eq(vec a, vec b) { return a.x == b.x && a.y == b.y; }

/* The simple funnel over ports (n of them, the first and last degenerate: start and goal);
 * writes the corners to path, returns their count (search.py funnel). */
static int funnel_run(const vec *pl, const vec *pr, int n, vec goal, vec *path) {
  int np_ = 0;
  path[np_++] = pl[0];
  vec apex = pl[0], left = pl[0], right = pl[0];
  int apex_i = 0, left_i = 0, right_i = 0;
  int i = 1;
  while (i < n) {
    vec L = pl[i], R = pr[i];
    if (area2(apex, right, R) >= 0.0) {
      if (v_eq(apex, right) || area2(apex, left, R) < 0.0) {
        right = R;
        right_i = i;
      } else {
        path[np_++] = left;
        apex = left;
        apex_i = left_i;
        left = right = apex;
        left_i = right_i = apex_i;
        i = apex_i + 1;
        continue;
      }
    }
    if (area2(apex, left, L) <= 0.0) {
      if (v_eq(apex, left) || area2(apex, right, L) > 0.0) {
        left = L;
        left_i = i;
      } else {
        path[np_++] = right;
        apex = right;
        apex_i = right_i;
        left = right = apex;
        left_i = right_i = apex_i;
        i = apex_i + 1;
        continue;
      }
    }
    i++;
  }
  if (!v_eq(path[np_ - 1], goal)) path[np_++] = goal;
  return np_;
}

static double seg_dist(vec p, vec a, vec b) {
  vec q = point_segment(p, a, b);
  return hypot(q.x - p.x, q.y - p.y);
}

/* Triangulation A* plus the funnel (search.py search_funnel with t_start != t_goal).
 *
 * P: (T, 3) ccw corners (x, y pairs); nbr: (T, 3) the triangle across edge k (k -> k+1) or
 * -1. Outputs the best channel (cap entries at most) and path (cap points at most).
 * Returns 1 when a path was found, 0 when the goal is unreachable, HP_CAPACITY or HP_NOMEM.
 */
int hp_search_funnel(const double *P_xy, const int *nbr, int T, double sx, double sy,
                     double gx, double gy, int t_start, int t_goal, int certify,
                     int max_goal_evaluations, double heuristic_weight, int cap,
                     int *channel_out, int *n_channel, double *path_xy, int *n_path,
                     double *length_out, long *expanded_out) {
  const vec *P = (const vec *)P_xy;
  vec start = {sx, sy}, goal = {gx, gy};
  double *ds = NULL, *dg = NULL, *best_ub = malloc((size_t)3 * T * sizeof(double));
  int node_cap = 1024, heap_cap = 1024, nn = 0, nh = 0, rc = 0;
  snode *nodes = malloc((size_t)node_cap * sizeof(snode));
  hentry *heap = malloc((size_t)heap_cap * sizeof(hentry));
  int *chain = malloc(((size_t)3 * T + 8) * sizeof(int));
  vec *pl = malloc(((size_t)3 * T + 8) * sizeof(vec));
  vec *pr = malloc(((size_t)3 * T + 8) * sizeof(vec));
  vec *path = malloc(((size_t)3 * T + 8) * sizeof(vec));
  if (!best_ub || !nodes || !heap || !chain || !pl || !pr || !path) {
    rc = HP_NOMEM;
    goto done;
  }
  if (certify) {
    ds = malloc((size_t)3 * T * sizeof(double));
    dg = malloc((size_t)3 * T * sizeof(double));
    if (!ds || !dg) {
      rc = HP_NOMEM;
      goto done;
    }
    for (int t = 0; t < T; t++)
      for (int k = 0; k < 3; k++) {
        vec a = P[3 * t + k], b = P[3 * t + (k + 1) % 3];
        ds[3 * t + k] = seg_dist(start, a, b);
        dg[3 * t + k] = seg_dist(goal, a, b);
      }
  }
  for (int i = 0; i < 3 * T; i++) best_ub[i] = INFINITY;
  double wh = heuristic_weight;
  nodes[nn++] = (snode){sx, sy, 0.0, t_start, -1};
  long counter = 1, expanded = 0;
  int evaluations = 0;
  double best_len = INFINITY;
  h_push(heap, &nh, (hentry){hypot(gx - sx, gy - sy), 0.0, 0, 0});
  while (nh > 0) {
    hentry e = h_pop(heap, &nh);
    if (e.f >= best_len * (1.0 - 1e-12)) break;
    expanded++;
    snode nd = nodes[e.node];
    int t = nd.t;
    if (t == t_goal) {
      int m = 0;
      for (int j = e.node; j >= 0; j = nodes[j].parent) {
        if (m >= 3 * T + 8) {
          rc = HP_NOMEM;
          goto done;
        }
        chain[m++] = nodes[j].t;
      }
      for (int a = 0, b = m - 1; a < b; a++, b--) {
        int tmp = chain[a];
        chain[a] = chain[b];
        chain[b] = tmp;
      }
      pl[0] = pr[0] = start;
      for (int j = 0; j + 1 < m; j++) {
        int tt = chain[j], u = chain[j + 1], k = 0;
        while (k < 3 && nbr[3 * tt + k] != u) k++;
        int k1 = k + 1 < 3 ? k + 1 : 0;
        pl[j + 1] = P[3 * tt + k1];
        pr[j + 1] = P[3 * tt + k];
      }
      pl[m] = pr[m] = goal;
      int np_ = funnel_run(pl, pr, m + 1, goal, path);
      double length = 0.0;
      for (int j = 0; j + 1 < np_; j++)
        length += hypot(path[j + 1].x - path[j].x, path[j + 1].y - path[j].y);
      evaluations++;
      if (length < best_len) {
        best_len = length;
        if (m > cap || np_ > cap) {
          rc = HP_CAPACITY;
          goto done;
        }
        memcpy(channel_out, chain, (size_t)m * sizeof(int));
        memcpy(path_xy, path, (size_t)np_ * sizeof(vec));
        *n_channel = m;
        *n_path = np_;
        rc = 1;
      }
      if (evaluations >= max_goal_evaluations) break;
      continue;
    }
    int parent_t = nd.parent >= 0 ? nodes[nd.parent].t : -1;
    for (int k = 0; k < 3; k++) {
      int u = nbr[3 * t + k];
      if (u < 0 || u == parent_t) continue;
      vec p0 = P[3 * t + k], p1 = P[3 * t + (k + 1) % 3];
      double ex = p1.x - p0.x, ey = p1.y - p0.y;
      double s = ((nd.x - p0.x) * ex + (nd.y - p0.y) * ey) / (ex * ex + ey * ey);
      s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
      double qx = p0.x + s * ex, qy = p0.y + s * ey;
      double gub = nd.gub + hypot(qx - nd.x, qy - nd.y);
      if (gub >= best_ub[3 * t + k]) continue;
      best_ub[3 * t + k] = gub;
      double glb2, f2;
      if (certify) {
        glb2 = e.glb >= ds[3 * t + k] ? e.glb : ds[3 * t + k];
        double v = glb2 + dg[3 * t + k];
        f2 = e.f >= v ? e.f : v;
      } else {
        glb2 = 0.0;
        f2 = gub + wh * hypot(gx - qx, gy - qy);
      }
      if (nn >= node_cap) {
        node_cap *= 2;
        snode *t2 = realloc(nodes, (size_t)node_cap * sizeof(snode));
        if (!t2) {
          rc = HP_NOMEM;
          goto done;
        }
        nodes = t2;
      }
      if (nh >= heap_cap) {
        heap_cap *= 2;
        hentry *t2 = realloc(heap, (size_t)heap_cap * sizeof(hentry));
        if (!t2) {
          rc = HP_NOMEM;
          goto done;
        }
        heap = t2;
      }
      nodes[nn] = (snode){qx, qy, gub, u, e.node};
      h_push(heap, &nh, (hentry){f2, glb2, counter, nn});
      nn++;
      counter++;
    }
  }
  *length_out = best_len;
  *expanded_out = expanded;
done:
  free(ds);
  free(dg);
  free(best_ub);
  free(nodes);
  free(heap);
  free(chain);
  free(pl);
  free(pr);
  free(path);
  return rc;
}

/* -- C-space helpers ------------------------------------------------------------------------ */

typedef struct {
  double key;
  int idx;
  double ex, ey;
} edge_k;

static int cmp_edge(const void *pa, const void *pb) {
  const edge_k *a = pa, *b = pb;
  if (a->key < b->key) return -1;
  if (a->key > b->key) return 1;
  return a->idx - b->idx;
}

static int lowest(const vec *v, int k) {
  int best = 0;
  for (int i = 1; i < k; i++)
    if (v[i].y < v[best].y || (v[i].y == v[best].y && v[i].x < v[best].x)) best = i;
  return best;
}

/* Minkowski sums of n convex ccw obstacles (V/off) with the convex ccw polygon D (nd vertices)
 * by merging edge sequences by angle (cspace.py grow_obstacles): obstacle i's sum has
 * off[i+1] - off[i] + nd vertices, written to out_xy at off[i] + i * nd. */
int hp_grow(const double *V_xy, const int *off, int n, const double *D_xy, int nd,
            double *out_xy) {
  const vec *V = (const vec *)V_xy, *D = (const vec *)D_xy;
  vec *out = (vec *)out_xy;
  int max_k = 0;
  for (int i = 0; i < n; i++)
    if (off[i + 1] - off[i] > max_k) max_k = off[i + 1] - off[i];
  edge_k *E = malloc((size_t)(max_k + nd + 1) * sizeof(edge_k));
  if (!E) return HP_NOMEM;
  const double two_pi = 2.0 * 3.14159265358979323846;
  int dl = lowest(D, nd);
  for (int i = 0; i < n; i++) {
    const vec *p = V + off[i];
    int k = off[i + 1] - off[i], m = 0;
    for (int j = 0; j < k + nd; j++) {
      vec a, b;
      int idx;
      if (j < k) {
        a = p[j];
        b = p[j + 1 < k ? j + 1 : 0];
        idx = j;
      } else {
        int q = j - k;
        a = D[q];
        b = D[q + 1 < nd ? q + 1 : 0];
        idx = max_k + q;
      }
      double ex = b.x - a.x, ey = b.y - a.y;
      double ang = atan2(ey, ex);
      if (ang < 0.0) ang += two_pi;
      if (ex == 0.0 && ey == 0.0) ang = 10.0;
      E[m].key = ang;
      E[m].idx = idx;
      E[m].ex = ex;
      E[m].ey = ey;
      m++;
    }
    qsort(E, (size_t)m, sizeof(edge_k), cmp_edge);
    int pl = lowest(p, k);
    vec p0 = {p[pl].x + D[dl].x, p[pl].y + D[dl].y};
    vec *o = out + off[i] + (size_t)i * nd;
    double ax = 0.0, ay = 0.0;
    o[0] = p0;
    for (int j = 0; j + 1 < m; j++) {
      ax += E[j].ex;
      ay += E[j].ey;
      o[j + 1].x = p0.x + ax;
      o[j + 1].y = p0.y + ay;
    }
  }
  free(E);
  return HP_OK;
}

/* Pairs (i < j) of convex ccw polygons whose closed sets may meet: bounding boxes within tol
 * and no separating edge normal with a gap above tol (conservative: touching counts). Writes
 * up to max_pairs pairs; returns how many there are (more than max_pairs: call again). Also
 * flags in inner[i] the polygons whose bounding box lies inside box by more than tol. */
int hp_touching_pairs(const double *V_xy, const int *off, int n, double tol, int *pairs,
                      int max_pairs, const double *box, unsigned char *inner) {
  const vec *V = (const vec *)V_xy;
  keyed *order = malloc(((size_t)n + 1) * sizeof(keyed));
  double *bb = malloc(4 * ((size_t)n + 1) * sizeof(double));
  int total = off[n];
  vec *N = malloc(((size_t)total + 1) * sizeof(vec));
  int *nn = malloc(((size_t)n + 1) * sizeof(int));
  if (!order || !bb || !N || !nn) {
    free(order);
    free(bb);
    free(N);
    free(nn);
    return HP_NOMEM;
  }
  for (int i = 0; i < n; i++) {
    double lx = INFINITY, ly = INFINITY, hx = -INFINITY, hy = -INFINITY;
    for (int j = off[i]; j < off[i + 1]; j++) {
      lx = fmin(lx, V[j].x);
      ly = fmin(ly, V[j].y);
      hx = fmax(hx, V[j].x);
      hy = fmax(hy, V[j].y);
    }
    bb[4 * i] = lx;
    bb[4 * i + 1] = ly;
    bb[4 * i + 2] = hx;
    bb[4 * i + 3] = hy;
    /* Strictly inside the box (xmin, ymin, xmax, ymax) by more than tol. */
    inner[i] = lx > box[0] + tol && ly > box[1] + tol && hx < box[2] - tol && hy < box[3] - tol;
    order[i].key = lx;
    order[i].idx = i;
    nn[i] = normals(V + off[i], off[i + 1] - off[i], N + off[i]);
  }
  qsort(order, (size_t)n, sizeof(keyed), cmp_keyed);
  int np_ = 0;
  for (int a = 0; a < n; a++) {
    int i = order[a].idx;
    for (int b = a + 1; b < n; b++) {
      int j = order[b].idx;
      if (bb[4 * j] > bb[4 * i + 2] + tol) break;
      if (bb[4 * j + 1] > bb[4 * i + 3] + tol || bb[4 * i + 1] > bb[4 * j + 3] + tol) continue;
      /* disjoint() with a negative tolerance: separated only by a clear gap. */
      if (disjoint(V + off[i], off[i + 1] - off[i], N + off[i], nn[i], V + off[j],
                   off[j + 1] - off[j], N + off[j], nn[j], -tol))
        continue;
      if (np_ < max_pairs) {
        pairs[2 * np_] = i < j ? i : j;
        pairs[2 * np_ + 1] = i < j ? j : i;
      }
      np_++;
    }
  }
  free(order);
  free(bb);
  free(N);
  free(nn);
  return np_;
}

/* Per point, the smallest distance to any of the convex ccw polygons (0 inside one). */
void hp_min_distance(const double *pts_xy, int n_pts, const double *V_xy, const int *off,
                     int n, double *out) {
  const vec *P = (const vec *)pts_xy, *V = (const vec *)V_xy;
  for (int p = 0; p < n_pts; p++) {
    double best = INFINITY;
    for (int i = 0; i < n && best > 0.0; i++) {
      int k = off[i + 1] - off[i];
      const vec *v = V + off[i];
      int inside = k >= 3;
      double d = INFINITY;
      for (int j = 0; j < k; j++) {
        vec w = v[j + 1 < k ? j + 1 : 0];
        if (cross3(v[j], w, P[p]) < 0.0) inside = 0;
        double dj = seg_dist(P[p], v[j], w);
        if (dj < d) d = dj;
      }
      if (inside) d = 0.0;
      if (d < best) best = d;
    }
    out[p] = best;
  }
}

/* The triangle (of T, corners P) containing (x, y) with the largest smallest edge margin
 * (triangulation.py Triangulation.locate); *margin gets that margin (m). */
int hp_locate(const double *P_xy, int T, double x, double y, double *margin) {
  const vec *P = (const vec *)P_xy;
  int best = -1;
  double bm = -INFINITY;
  for (int t = 0; t < T; t++) {
    double m = INFINITY;
    for (int k = 0; k < 3; k++) {
      vec u = P[3 * t + k], v = P[3 * t + (k + 1) % 3];
      double ex = v.x - u.x, ey = v.y - u.y;
      double s = (ex * (y - u.y) - ey * (x - u.x)) / hypot(ex, ey);
      if (s < m) m = s;
    }
    if (m > bm) {
      bm = m;
      best = t;
    }
  }
  *margin = bm;
  return best;
}

/* Triangle's output (ccw triangles, neighbours opposite each vertex) as the arrays of a
 * Triangulation: int64 triangles, neighbours across edge k (k -> k+1) as int64 and int32,
 * areas, centroids and (T, 3, 2) corners. Returns how many triangles are clockwise or of area
 * at most min_area (the caller then takes the general path) or HP_OK. */
int hp_triangle_arrays(const double *pts_xy, const int *tris_in, const int *nbr_in, int T,
                       double min_area, long *tris, long *nbr, int *nbr32, double *areas,
                       double *centroids, double *corners) {
  const vec *P = (const vec *)pts_xy;
  int bad = 0;
  for (int t = 0; t < T; t++) {
    vec a = P[tris_in[3 * t]], b = P[tris_in[3 * t + 1]], c = P[tris_in[3 * t + 2]];
    double cr = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if (!(0.5 * cr > min_area)) bad++;
    areas[t] = 0.5 * fabs(cr);
    centroids[2 * t] = (a.x + b.x + c.x) / 3.0;
    centroids[2 * t + 1] = (a.y + b.y + c.y) / 3.0;
    for (int k = 0; k < 3; k++) {
      tris[3 * t + k] = tris_in[3 * t + k];
      int o = nbr_in[3 * t + (k + 2) % 3]; /* across edge k: opposite vertex k + 2 */
      nbr[3 * t + k] = o;
      nbr32[3 * t + k] = o;
      vec p = P[tris_in[3 * t + k]];
      corners[6 * t + 2 * k] = p.x;
      corners[6 * t + 2 * k + 1] = p.y;
    }
  }
  return bad;
}
