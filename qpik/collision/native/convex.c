/* Signed distances between convex shapes from their support functions: GJK for the
   distance of separate shapes, EPA for the depth of overlapping ones.

   A shape is a convex core (a point, a segment, a box, a cylinder or the convex hull of
   a vertex set) grown by a radius (a sphere is a point grown by its radius, a capsule a
   segment): the distance of two shapes is the distance of their cores less both radii,
   so GJK works on the cores alone, where it ends in finitely many steps for every core
   but the cylinder's.

   GJK (Gilbert, Johnson & Keerthi 1988) looks for the point v of the Minkowski difference
   A - B closest to the origin: it keeps a simplex of at most four points w = s_A(-v) -
   s_B(v) of A - B, replaces v by the simplex's point closest to the origin, and stops
   when a new support point brings v no closer (|v|^2 - v.w within a relative 1e-12 of
   |v|^2). The witness points are the same barycentric combination of the simplex's
   points on A and on B. When the origin is inside the simplex the cores overlap, and
   EPA (van den Bergen 2001) grows a polytope inside A - B from that simplex towards the
   face of A - B nearest the origin: its distance is the depth, its normal the direction
   in which B leaves A.

   A hull's support is found by climbing its vertex graph (each step to the neighbour
   farthest along the direction) from the vertex of the previous call: a linear
   function's only local maxima on a convex polytope's graph are its global ones, and
   GJK's directions change little from call to call, so a climb takes a few steps
   instead of a pass over every vertex.

   Shape data (the ``size`` input of the generated contact functions), in metres:
   sphere [r]; capsule [r, L] (segment of length L along local z, centred); box
   [sx, sy, sz] (edge lengths); cylinder [r, L]; hull [m, e_+x, e_-x, e_+y, e_-y, e_+z, e_-z,
   x0, y0, z0, ..., x_{m-1}, y_{m-1}, z_{m-1}, start_0, ..., start_m, neighbours...] (e: the
   vertex extreme along each local axis, where a climb starts; the neighbours of vertex i
   at indices start_i .. start_{i+1} - 1 of the neighbour list); half-space [] (z <= 0 of
   its frame).
   Poses are 4x4, column-major (CasADi's order). */

#include <math.h>
#include <string.h>

enum { QPIK_SPHERE = 0, QPIK_CAPSULE = 1, QPIK_BOX = 2, QPIK_CYLINDER = 3, QPIK_HULL = 4,
       QPIK_HALFSPACE = 5 };

#define QPIK_GJK_ITERATIONS 128
#define QPIK_EPA_ITERATIONS 96
#define QPIK_EPA_VERTICES 128
#define QPIK_EPA_FACES 256
#define QPIK_EPA_EDGES 192

typedef struct {
  int kind;
  double radius;         /* grown by: a sphere's or a capsule's radius, 0 otherwise */
  double extent[3];      /* box: half edges; segment: (0, 0, L/2); cylinder: (r, 0, L/2) */
  const double* data;    /* a hull's vertex count, vertices, starts and neighbours */
  long count, hint;      /* a hull's vertex count, and the vertex its last support found */
  const double* T;       /* pose, 4x4 column-major */
} qpik_core;

static double qpik_dot(const double* a, const double* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void qpik_cross(const double* a, const double* b, double* out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

static void qpik_sub(const double* a, const double* b, double* out) {
  out[0] = a[0] - b[0]; out[1] = a[1] - b[1]; out[2] = a[2] - b[2];
}

static void qpik_core_of(int kind, const double* data, const double* T, qpik_core* c) {
  c->kind = kind; c->radius = 0.0; c->data = data; c->count = 0; c->hint = -1; c->T = T;
  c->extent[0] = c->extent[1] = c->extent[2] = 0.0;
  switch (kind) {
    case QPIK_SPHERE: c->radius = data[0]; break;
    case QPIK_CAPSULE: c->radius = data[0]; c->extent[2] = 0.5 * data[1]; break;
    case QPIK_BOX: c->extent[0] = 0.5 * data[0]; c->extent[1] = 0.5 * data[1];
                   c->extent[2] = 0.5 * data[2]; break;
    case QPIK_CYLINDER: c->extent[0] = data[0]; c->extent[2] = 0.5 * data[1]; break;
    case QPIK_HULL: c->count = (long)data[0]; break;
    default: break;
  }
}

/* The point of the core farthest along the world direction d, in world coordinates. */
static void qpik_support(qpik_core* c, const double* d, double* out) {
  const double* T = c->T;
  double l[3], s[3];
  long i;
  for (i = 0; i < 3; ++i) l[i] = T[4 * i] * d[0] + T[4 * i + 1] * d[1] + T[4 * i + 2] * d[2];
  s[0] = s[1] = s[2] = 0.0;
  switch (c->kind) {
    case QPIK_CAPSULE: s[2] = l[2] >= 0 ? c->extent[2] : -c->extent[2]; break;
    case QPIK_BOX:
      for (i = 0; i < 3; ++i) s[i] = l[i] >= 0 ? c->extent[i] : -c->extent[i];
      break;
    case QPIK_CYLINDER: {
      const double radial = sqrt(l[0] * l[0] + l[1] * l[1]);
      if (radial > 0) { s[0] = c->extent[0] * l[0] / radial; s[1] = c->extent[0] * l[1] / radial; }
      s[2] = l[2] >= 0 ? c->extent[2] : -c->extent[2];
      break;
    }
    case QPIK_HULL: {
      const double* v = c->data + 7;
      const double* start = v + 3 * c->count;
      const double* next = start + c->count + 1;
      long at = c->hint, best;
      if (at < 0) {  /* first call: from the vertex extreme along l's largest component */
        const double x = fabs(l[0]), y = fabs(l[1]), z = fabs(l[2]);
        const int axis = x >= y && x >= z ? 0 : (y >= z ? 1 : 2);
        at = (long)c->data[1 + 2 * axis + (l[axis] < 0)];
      }
      best = at;
      double most = qpik_dot(v + 3 * at, l);
      for (;;) {  /* to the best neighbour, while one is farther along l */
        const long end = (long)start[at + 1];
        long k;
        for (k = (long)start[at]; k < end; ++k) {
          const long j = (long)next[k];
          const double value = qpik_dot(v + 3 * j, l);
          if (value > most) { most = value; best = j; }
        }
        if (best == at) break;
        at = best;
      }
      c->hint = best;
      s[0] = v[3 * best]; s[1] = v[3 * best + 1]; s[2] = v[3 * best + 2];
      break;
    }
    default: break;  /* a sphere's core is its centre */
  }
  for (i = 0; i < 3; ++i) out[i] = T[12 + i] + T[i] * s[0] + T[4 + i] * s[1] + T[8 + i] * s[2];
}

typedef struct {
  double w[4][3], a[4][3], b[4][3];  /* points of A - B, and their points on A and on B */
  double lambda[4];
  int count;
} qpik_simplex;

static void qpik_keep(qpik_simplex* s, const int* which, const double* lambda, int count) {
  qpik_simplex out;
  int i;
  for (i = 0; i < count; ++i) {
    memcpy(out.w[i], s->w[which[i]], sizeof out.w[i]);
    memcpy(out.a[i], s->a[which[i]], sizeof out.a[i]);
    memcpy(out.b[i], s->b[which[i]], sizeof out.b[i]);
    out.lambda[i] = lambda[i];
  }
  out.count = count;
  *s = out;
}

/* The closest point to the origin of a flat triangle (i, j, k) of s, which has no
   interior to project on: the nearest of its edges' closest points, as weights on the
   edge's ends (or on one end), as qpik_triangle gives its answers. */
static double qpik_flat_triangle(const qpik_simplex* s, int i, int j, int k, int* which, double* lambda,
                                 int* count) {
  int n, best_which[2], sub[2], n_sub;
  double best = INFINITY, sub_lambda[2], value, q[3];
  static const int ends[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  const int ids[3] = {i, j, k};
  for (n = 0; n < 3; ++n) {
    const double *P = s->w[ids[ends[n][0]]], *Q = s->w[ids[ends[n][1]]];
    double pq[3], t, length;
    int m;
    qpik_sub(Q, P, pq);
    length = qpik_dot(pq, pq);
    t = length > 0 ? -qpik_dot(P, pq) / length : 0.0;
    t = t < 0 ? 0 : (t > 1 ? 1 : t);
    for (m = 0; m < 3; ++m) q[m] = P[m] + t * pq[m];
    value = qpik_dot(q, q);
    if (value < best) {
      best = value;
      sub[0] = ids[ends[n][0]]; sub[1] = ids[ends[n][1]];
      sub_lambda[0] = 1 - t; sub_lambda[1] = t;
    }
  }
  n_sub = 0;
  for (n = 0; n < 2; ++n)
    if (sub_lambda[n] > 0) { best_which[n_sub] = sub[n]; lambda[n_sub] = sub_lambda[n]; n_sub++; }
  for (n = 0; n < n_sub; ++n) which[n] = best_which[n];
  *count = n_sub;
  return best;
}

/* The closest point to the origin of triangle (i, j, k) of s, as barycentric weights on
   the smallest sub-simplex that holds it (Ericson, Real-Time Collision Detection, 5.1.5). */
static double qpik_triangle(const qpik_simplex* s, int i, int j, int k, int* which, double* lambda,
                            int* count) {
  const double *A = s->w[i], *B = s->w[j], *C = s->w[k];
  double ab[3], ac[3], ap[3], bp[3], cp[3], d1, d2, d3, d4, d5, d6, va, vb, vc, v, w, denom, p[3];
  int n;
  qpik_sub(B, A, ab); qpik_sub(C, A, ac);
  ap[0] = -A[0]; ap[1] = -A[1]; ap[2] = -A[2];
  d1 = qpik_dot(ab, ap); d2 = qpik_dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) { which[0] = i; lambda[0] = 1; *count = 1; return qpik_dot(A, A); }
  bp[0] = -B[0]; bp[1] = -B[1]; bp[2] = -B[2];
  d3 = qpik_dot(ab, bp); d4 = qpik_dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) { which[0] = j; lambda[0] = 1; *count = 1; return qpik_dot(B, B); }
  vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    v = d1 / (d1 - d3);
    which[0] = i; which[1] = j; lambda[0] = 1 - v; lambda[1] = v; *count = 2;
    for (n = 0; n < 3; ++n) p[n] = A[n] + v * ab[n];
    return qpik_dot(p, p);
  }
  cp[0] = -C[0]; cp[1] = -C[1]; cp[2] = -C[2];
  d5 = qpik_dot(ab, cp); d6 = qpik_dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) { which[0] = k; lambda[0] = 1; *count = 1; return qpik_dot(C, C); }
  vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    w = d2 / (d2 - d6);
    which[0] = i; which[1] = k; lambda[0] = 1 - w; lambda[1] = w; *count = 2;
    for (n = 0; n < 3; ++n) p[n] = A[n] + w * ac[n];
    return qpik_dot(p, p);
  }
  va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    which[0] = j; which[1] = k; lambda[0] = 1 - w; lambda[1] = w; *count = 2;
    for (n = 0; n < 3; ++n) p[n] = B[n] + w * (C[n] - B[n]);
    return qpik_dot(p, p);
  }
  if (!(va + vb + vc > 1e-20 * (qpik_dot(ab, ab) * qpik_dot(ac, ac))))
    return qpik_flat_triangle(s, i, j, k, which, lambda, count);
  denom = 1.0 / (va + vb + vc);
  v = vb * denom; w = vc * denom;
  which[0] = i; which[1] = j; which[2] = k;
  lambda[0] = 1 - v - w; lambda[1] = v; lambda[2] = w; *count = 3;
  for (n = 0; n < 3; ++n) p[n] = A[n] + v * ab[n] + w * ac[n];
  return qpik_dot(p, p);
}

/* Whether the origin and vertex d of s lie on opposite sides of the plane of (a, b, c). */
static int qpik_outside(const qpik_simplex* s, int a, int b, int c, int d) {
  double ab[3], ac[3], normal[3], ad[3];
  const double* A = s->w[a];
  qpik_sub(s->w[b], A, ab); qpik_sub(s->w[c], A, ac); qpik_sub(s->w[d], A, ad);
  qpik_cross(ab, ac, normal);
  return -qpik_dot(normal, A) * qpik_dot(normal, ad) <= 0;
}

/* Reduces s to the smallest sub-simplex holding its point closest to the origin and sets
   the barycentric weights; 1 when the origin is inside a full tetrahedron. */
static int qpik_closest(qpik_simplex* s) {
  int which[4], count, best_which[4], best_count = 0, f;
  double lambda[4], best_lambda[4], best = INFINITY;
  if (s->count == 1) {
    s->lambda[0] = 1;
    return 0;
  }
  if (s->count == 2) {
    double ab[3], t, length;
    qpik_sub(s->w[1], s->w[0], ab);
    length = qpik_dot(ab, ab);
    t = length > 0 ? -qpik_dot(s->w[0], ab) / length : 0.0;
    if (t <= 0) { which[0] = 0; lambda[0] = 1; qpik_keep(s, which, lambda, 1); }
    else if (t >= 1) { which[0] = 1; lambda[0] = 1; qpik_keep(s, which, lambda, 1); }
    else { s->lambda[0] = 1 - t; s->lambda[1] = t; }
    return 0;
  }
  if (s->count == 3) {
    qpik_triangle(s, 0, 1, 2, which, lambda, &count);
    qpik_keep(s, which, lambda, count);
    return 0;
  }
  {
    static const int faces[4][4] = {{0, 1, 2, 3}, {0, 1, 3, 2}, {0, 2, 3, 1}, {1, 2, 3, 0}};
    double e1[3], e2[3], e3[3], normal[3], volume, size;
    qpik_sub(s->w[1], s->w[0], e1); qpik_sub(s->w[2], s->w[0], e2); qpik_sub(s->w[3], s->w[0], e3);
    qpik_cross(e1, e2, normal);
    volume = fabs(qpik_dot(normal, e3));
    size = sqrt(qpik_dot(e1, e1) * qpik_dot(e2, e2) * qpik_dot(e3, e3));
    for (f = 0; f < 4; ++f) {
      const int* face = faces[f];
      /* a flat tetrahedron holds no origin: every face is a candidate */
      if (!(volume > 1e-9 * size) || qpik_outside(s, face[0], face[1], face[2], face[3])) {
        const double value = qpik_triangle(s, face[0], face[1], face[2], which, lambda, &count);
        if (value < best) {
          best = value; best_count = count;
          memcpy(best_which, which, sizeof which); memcpy(best_lambda, lambda, sizeof lambda);
        }
      }
    }
    if (best_count == 0) return 1;  /* the origin is inside */
    qpik_keep(s, best_which, best_lambda, best_count);
    return 0;
  }
}

static void qpik_point(const qpik_simplex* s, const double (*points)[3], double* out) {
  int i, n;
  out[0] = out[1] = out[2] = 0.0;
  for (i = 0; i < s->count; ++i)
    for (n = 0; n < 3; ++n) out[n] += s->lambda[i] * points[i][n];
}

/* Adds to s the support point of A - B along d (world); returns that point's slot. */
static int qpik_add(qpik_simplex* s, qpik_core* A, qpik_core* B, const double* d) {
  double minus[3];
  const int i = s->count++;
  minus[0] = -d[0]; minus[1] = -d[1]; minus[2] = -d[2];
  qpik_support(A, d, s->a[i]);
  qpik_support(B, minus, s->b[i]);
  qpik_sub(s->a[i], s->b[i], s->w[i]);
  return i;
}

typedef struct { int v[3]; double normal[3], distance; int alive; } qpik_face;

static int qpik_face_of(qpik_face* f, const double (*w)[3], int a, int b, int c, const double* inside) {
  double ab[3], ac[3], length, to[3];
  int i;
  f->v[0] = a; f->v[1] = b; f->v[2] = c; f->alive = 1;
  qpik_sub(w[b], w[a], ab); qpik_sub(w[c], w[a], ac);
  qpik_cross(ab, ac, f->normal);
  length = sqrt(qpik_dot(f->normal, f->normal));
  if (!(length > 1e-300)) return 0;
  for (i = 0; i < 3; ++i) f->normal[i] /= length;
  if (inside) {  /* orient away from a point inside the polytope */
    qpik_sub(w[a], inside, to);
    if (qpik_dot(f->normal, to) < 0) {
      f->v[1] = c; f->v[2] = b;
      for (i = 0; i < 3; ++i) f->normal[i] = -f->normal[i];
    }
  }
  f->distance = qpik_dot(f->normal, w[a]);
  return 1;
}

/* The witness points of face f of EPA's polytope (its vertices' points of A - B, A and
   B): the weights of the origin's projection on it; *inside says whether the projection
   fell within the triangle. */
static void qpik_epa_witness(const qpik_face* f, const double (*fw)[3], const double (*fa)[3],
                             const double (*fb)[3], double* p_a, double* p_b, int* inside) {
  qpik_simplex face;
  int which[3], count, i, k;
  double lambda[3];
  for (i = 0; i < 3; ++i) {
    memcpy(face.a[i], fa[i], sizeof face.a[i]);
    memcpy(face.b[i], fb[i], sizeof face.b[i]);
    /* the face shifted to the origin, whose closest point is then the projection */
    for (k = 0; k < 3; ++k) face.w[i][k] = fw[i][k] - f->distance * f->normal[k];
  }
  face.count = 3;
  qpik_triangle(&face, 0, 1, 2, which, lambda, &count);
  qpik_keep(&face, which, lambda, count);
  qpik_point(&face, (const double(*)[3])face.a, p_a);
  qpik_point(&face, (const double(*)[3])face.b, p_b);
  *inside = count == 3;
}

/* EPA's polytope inside A - B: its vertices, their points on A and on B, a point inside
   it, and its faces (a face dies when a later vertex sees it). */
typedef struct {
  double w[QPIK_EPA_VERTICES][3], a[QPIK_EPA_VERTICES][3], b[QPIK_EPA_VERTICES][3], inside[3];
  qpik_face faces[QPIK_EPA_FACES];
  int nv, nf;
} qpik_polytope;

/* Grows the simplex into a tetrahedron of A - B (the origin may lie on its boundary);
   returns 0 when A - B is too flat for one. */
static int qpik_tetrahedron(qpik_simplex* s, qpik_core* A, qpik_core* B) {
  static const double axes[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  int k;
  for (k = 0; k < 6 && s->count < 4; ++k) {
    double e1[3], e2[3], normal[3], gap;
    const int slot = qpik_add(s, A, B, axes[k]);
    qpik_sub(s->w[slot], s->w[0], e1);
    if (s->count == 2) gap = sqrt(qpik_dot(e1, e1));
    else if (s->count == 3) {
      qpik_sub(s->w[1], s->w[0], e2);
      qpik_cross(e2, e1, normal);
      gap = sqrt(qpik_dot(normal, normal));
    } else {
      double e3[3];
      qpik_sub(s->w[1], s->w[0], e2); qpik_sub(s->w[2], s->w[0], e3);
      qpik_cross(e2, e3, normal);
      gap = fabs(qpik_dot(normal, e1));
    }
    if (!(gap > 1e-12)) s->count--;  /* adds no dimension */
  }
  return !(s->count < 4);
}

/* The polytope of the tetrahedron s: its four vertices and faces; 0 when a face degenerates. */
static int qpik_polytope_of(qpik_polytope* P, const qpik_simplex* s) {
  static const int start[4][3] = {{0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}};
  int i, k;
  P->nv = 4;
  P->nf = 0;
  for (i = 0; i < 4; ++i) {
    memcpy(P->w[i], s->w[i], sizeof P->w[i]); memcpy(P->a[i], s->a[i], sizeof P->a[i]);
    memcpy(P->b[i], s->b[i], sizeof P->b[i]);
  }
  for (k = 0; k < 3; ++k) P->inside[k] = 0.25 * (P->w[0][k] + P->w[1][k] + P->w[2][k] + P->w[3][k]);
  for (i = 0; i < 4; ++i)
    if (!qpik_face_of(P->faces + P->nf++, (const double(*)[3])P->w, start[i][0], start[i][1], start[i][2],
                      P->inside))
      return 0;
  return 1;
}

/* Adds to P the support point of A - B along face f's normal; returns its index. */
static int qpik_add_vertex(qpik_polytope* P, qpik_core* A, qpik_core* B, const qpik_face* f) {
  const int fresh = P->nv++;
  double minus[3];
  int k;
  qpik_support(A, f->normal, P->a[fresh]);
  for (k = 0; k < 3; ++k) minus[k] = -f->normal[k];
  qpik_support(B, minus, P->b[fresh]);
  qpik_sub(P->a[fresh], P->b[fresh], P->w[fresh]);
  return fresh;
}

/* Removes every face the vertex fresh sees, leaving the horizon's edges in order in edges
   (*count of them); returns 0 when the horizon has more than QPIK_EPA_EDGES. */
static int qpik_remove_seen(qpik_polytope* P, int fresh, int (*edges)[2], int* count) {
  int i, k, ne = 0, room = 1;
  for (i = 0; i < P->nf; ++i) {
    qpik_face* f = P->faces + i;
    double to[3];
    if (!f->alive) continue;
    qpik_sub(P->w[fresh], P->w[f->v[0]], to);
    if (qpik_dot(f->normal, to) > 0) {
      f->alive = 0;
      for (k = 0; k < 3; ++k) {
        const int e0 = f->v[k], e1 = f->v[(k + 1) % 3];
        int j, shared = -1;
        for (j = 0; j < ne; ++j)
          if (edges[j][0] == e1 && edges[j][1] == e0) { shared = j; break; }
        if (shared >= 0) { edges[shared][0] = edges[ne - 1][0]; edges[shared][1] = edges[ne - 1][1]; ne--; }
        else if (ne < QPIK_EPA_EDGES) { edges[ne][0] = e0; edges[ne][1] = e1; ne++; }
        else { room = 0; break; }
      }
    }
  }
  *count = ne;
  return room;
}

/* Closes the hole with a face from each horizon edge to fresh, compacting the face list
   first where it would overflow; returns 0 when there is no room even then. */
static int qpik_add_faces(qpik_polytope* P, int fresh, int (*edges)[2], int ne) {
  int i, k;
  if (P->nf + ne > QPIK_EPA_FACES) {
    int alive = 0;
    for (i = 0; i < P->nf; ++i) if (P->faces[i].alive) P->faces[alive++] = P->faces[i];
    P->nf = alive;
    if (P->nf + ne > QPIK_EPA_FACES) return 0;
  }
  for (k = 0; k < ne; ++k)
    if (qpik_face_of(P->faces + P->nf, (const double(*)[3])P->w, edges[k][0], edges[k][1], fresh, P->inside))
      P->nf++;
  return 1;
}

/* Face f's vertices: their points in A - B, on A and on B. */
static void qpik_face_points(const qpik_polytope* P, const qpik_face* f, double (*fw)[3], double (*fa)[3],
                             double (*fb)[3]) {
  int k;
  for (k = 0; k < 3; ++k) {
    memcpy(fw[k], P->w[f->v[k]], sizeof fw[k]);
    memcpy(fa[k], P->a[f->v[k]], sizeof fa[k]);
    memcpy(fb[k], P->b[f->v[k]], sizeof fb[k]);
  }
}

/* The witness points of the nearest face, kept. A flat face of A - B is several coplanar
   triangles, and the origin's projection may lie in another one than the kept one: that
   one's weights give the witness points. */
static void qpik_epa_witnesses(const qpik_polytope* P, const qpik_face* kept, double* p_a, double* p_b) {
  double kept_w[3][3], kept_a[3][3], kept_b[3][3];
  int i, inside_face = 0;
  qpik_face_points(P, kept, kept_w, kept_a, kept_b);
  qpik_epa_witness(kept, (const double(*)[3])kept_w, (const double(*)[3])kept_a,
                   (const double(*)[3])kept_b, p_a, p_b, &inside_face);
  for (i = 0; i < P->nf && !inside_face; ++i) {
    const qpik_face* f = P->faces + i;
    double fw[3][3], fa[3][3], fb[3][3];
    if (!f->alive || qpik_dot(f->normal, kept->normal) < 1 - 1e-9 ||
        fabs(f->distance - kept->distance) > 1e-9)
      continue;
    qpik_face_points(P, f, fw, fa, fb);
    qpik_epa_witness(f, (const double(*)[3])fw, (const double(*)[3])fa, (const double(*)[3])fb, p_a,
                     p_b, &inside_face);
    if (!inside_face)  /* back to the kept face's answer */
      qpik_epa_witness(kept, (const double(*)[3])kept_w, (const double(*)[3])kept_a,
                       (const double(*)[3])kept_b, p_a, p_b, &inside_face);
  }
}

/* EPA from a simplex holding the origin: the depth (>= 0), the unit direction n in which B
   leaves A, and the witness points. Returns 0 when the polytope degenerates. */
static int qpik_epa(qpik_simplex* s, qpik_core* A, qpik_core* B, double* depth, double* n,
                    double* p_a, double* p_b) {
  qpik_polytope P;
  qpik_face kept;
  int edges[QPIK_EPA_EDGES][2];
  int i, k, iteration, best = -1;
  if (!qpik_tetrahedron(s, A, B) || !qpik_polytope_of(&P, s)) return 0;
  for (iteration = 0; iteration < QPIK_EPA_ITERATIONS; ++iteration) {
    double nearest = INFINITY;
    int ne, fresh, choice = -1;
    for (i = 0; i < P.nf; ++i)
      if (P.faces[i].alive && P.faces[i].distance < nearest) { nearest = P.faces[i].distance; choice = i; }
    /* the nearest face's distance only grows; a drop means the polytope lost its shape to
       rounding (faces of a curved shape become tiny): keep the last good face */
    if (choice < 0 || (best >= 0 && nearest < kept.distance - 1e-12)) break;
    best = choice;
    kept = P.faces[best];
    if (P.nv == QPIK_EPA_VERTICES) break;
    fresh = qpik_add_vertex(&P, A, B, &kept);
    if (qpik_dot(kept.normal, P.w[fresh]) - nearest <= 1e-10) break;  /* the face is on A - B's boundary */
    if (!qpik_remove_seen(&P, fresh, edges, &ne) || !qpik_add_faces(&P, fresh, edges, ne)) break;
  }
  if (best < 0) return 0;
  qpik_epa_witnesses(&P, &kept, p_a, p_b);
  *depth = kept.distance > 0 ? kept.distance : 0.0;
  for (k = 0; k < 3; ++k) n[k] = kept.normal[k];
  return 1;
}

/* The signed distance of the cores (negative: the depth of their overlap), witness
   points on each, and the unit normal from A to B. */
static void qpik_cores(qpik_core* A, qpik_core* B, double* d, double* p_a, double* p_b, double* n) {
  qpik_simplex s, before;
  double v[3], start[3], gap[3], depth, previous = INFINITY;
  int iteration, k, overlap = 0;
  s.count = 0;
  qpik_sub(A->T + 12, B->T + 12, start);  /* A - B lies around the difference of the centres */
  if (qpik_dot(start, start) == 0) start[0] = 1.0;
  qpik_add(&s, A, B, start);
  for (iteration = 0; iteration < QPIK_GJK_ITERATIONS; ++iteration) {
    double vv, minus[3];
    int slot, i, repeated = 0;
    if (qpik_closest(&s)) { overlap = 1; break; }  /* the origin is inside the tetrahedron */
    qpik_point(&s, (const double(*)[3])s.w, v);
    vv = qpik_dot(v, v);
    if (vv < 1e-24) { overlap = 1; break; }  /* touching or overlapping */
    if (!(vv < previous)) {
      /* no progress (a sliver simplex on a curved shape): the last simplex is the answer */
      s = before;
      qpik_point(&s, (const double(*)[3])s.w, v);
      break;
    }
    previous = vv;
    before = s;
    minus[0] = -v[0]; minus[1] = -v[1]; minus[2] = -v[2];
    slot = qpik_add(&s, A, B, minus);
    for (i = 0; i < slot; ++i) {
      double step[3];
      qpik_sub(s.w[slot], s.w[i], step);
      if (qpik_dot(step, step) < 1e-30) repeated = 1;
    }
    if (repeated || vv - qpik_dot(v, s.w[slot]) <= 1e-12 * vv) { s.count--; break; }
  }
  if (!overlap) {
    const double length = sqrt(qpik_dot(v, v));
    qpik_point(&s, (const double(*)[3])s.a, p_a);
    qpik_point(&s, (const double(*)[3])s.b, p_b);
    *d = length;
    for (k = 0; k < 3; ++k) n[k] = -v[k] / length;  /* v = p_a - p_b */
    return;
  }
  if (qpik_epa(&s, A, B, &depth, n, p_a, p_b)) {
    *d = -depth;
    return;
  }
  /* touching with no volume to grow into: distance 0, the normal along the centres */
  if (s.count > 4) s.count = 4;
  for (k = 0; k < s.count; ++k) s.lambda[k] = 1.0 / s.count;
  qpik_point(&s, (const double(*)[3])s.a, p_a);
  qpik_point(&s, (const double(*)[3])s.b, p_b);
  qpik_sub(B->T + 12, A->T + 12, gap);
  {
    const double length = sqrt(qpik_dot(gap, gap));
    if (length > 0) for (k = 0; k < 3; ++k) n[k] = gap[k] / length;
    else { n[0] = 0; n[1] = 0; n[2] = 1; }
  }
  *d = 0.0;
}

/* A half-space (z <= 0 of pose P) and core C: the height of C's lowest point. */
static void qpik_half_space(const double* P, qpik_core* C, double* d, double* p_plane, double* p_c,
                            double* n) {
  double down[3], lowest[3], height;
  int k;
  for (k = 0; k < 3; ++k) { n[k] = P[8 + k]; down[k] = -n[k]; }
  qpik_support(C, down, lowest);
  height = n[0] * (lowest[0] - P[12]) + n[1] * (lowest[1] - P[13]) + n[2] * (lowest[2] - P[14]);
  for (k = 0; k < 3; ++k) { p_c[k] = lowest[k]; p_plane[k] = lowest[k] - height * n[k]; }
  *d = height;
}

/* The signed distance of shapes a and b (kinds and data as above, poses T_a and T_b),
   the witness points on each and the unit normal from a to b. */
static void qpik_convex_contact(int kind_a, const double* data_a, const double* T_a, int kind_b,
                                const double* data_b, const double* T_b, double* d, double* p_a,
                                double* p_b, double* n) {
  qpik_core A, B;
  int k;
  if (kind_a == QPIK_HALFSPACE) {
    qpik_core_of(kind_b, data_b, T_b, &B);
    qpik_half_space(T_a, &B, d, p_a, p_b, n);
    *d -= B.radius;
    for (k = 0; k < 3; ++k) p_b[k] -= B.radius * n[k];
    return;
  }
  if (kind_b == QPIK_HALFSPACE) {
    qpik_core_of(kind_a, data_a, T_a, &A);
    qpik_half_space(T_b, &A, d, p_b, p_a, n);
    *d -= A.radius;
    for (k = 0; k < 3; ++k) { p_a[k] -= A.radius * n[k]; n[k] = -n[k]; }
    return;
  }
  qpik_core_of(kind_a, data_a, T_a, &A);
  qpik_core_of(kind_b, data_b, T_b, &B);
  qpik_cores(&A, &B, d, p_a, p_b, n);
  *d -= A.radius + B.radius;
  for (k = 0; k < 3; ++k) { p_a[k] += A.radius * n[k]; p_b[k] -= B.radius * n[k]; }
}

/* CasADi's C interface to qpik_convex_contact for shapes of two kinds: a function NAME of
   (size_a, T_a, size_b, T_b) to (distance, point_a, point_b, normal), and its work sizes.
   qpik.collision.convex writes one QPIK_CONVEX_FUNCTION line for each pair of kinds (the
   rest of the interface comes from qpik.compiled.c_interface). */
static int qpik_convex_casadi(int kind_a, int kind_b, const casadi_real** arg, casadi_real** res) {
  double d, p_a[3], p_b[3], n[3];
  int k;
  qpik_convex_contact(kind_a, arg[0], arg[1], kind_b, arg[2], arg[3], &d, p_a, p_b, n);
  if (res[0]) res[0][0] = d;
  for (k = 0; k < 3; ++k) {
    if (res[1]) res[1][k] = p_a[k];
    if (res[2]) res[2][k] = p_b[k];
    if (res[3]) res[3][k] = n[k];
  }
  return 0;
}

static int qpik_convex_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w) {
  *sz_arg = 4; *sz_res = 4; *sz_iw = 0; *sz_w = 0;
  return 0;
}

#define QPIK_CONVEX_FUNCTION(NAME, KIND_A, KIND_B)                                             \
  CASADI_SYMBOL_EXPORT int NAME(const casadi_real** arg, casadi_real** res, casadi_int* iw,    \
                                casadi_real* w, int mem) {                                     \
    (void)iw; (void)w; (void)mem;                                                              \
    return qpik_convex_casadi(KIND_A, KIND_B, arg, res);                                       \
  }                                                                                            \
  CASADI_SYMBOL_EXPORT int NAME##_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, \
                                       casadi_int* sz_w) {                                     \
    return qpik_convex_work(sz_arg, sz_res, sz_iw, sz_w);                                      \
  }
