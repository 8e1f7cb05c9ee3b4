/* qpik's whole control step in one call (see qpik/native_step.py): the compiled problem,
   its staged rows and the active-row packer (each a function of CasADi's C interface),
   then DAQP for every priority level, each lower one with the rows that freeze the levels
   above and the soft hold of the rows dropped from them (qpik/problem.py), each answer
   projected onto the bounds, and the command written. Whatever this call does not handle
   (an empty box, a non-finite input, more active rows than the QPs hold, a change of rank
   of the frozen rows, a failed solve) it reports by a status and leaves to the caller:
   then nothing of the step's outcome has been written (the command read is as it was). The layouts of qpik_piece, qpik_level and qpik_step are mirrored by
   native_step.py; qpik_daqp is daqp_driver.c's, which is compiled before this file. */
#include <math.h>

enum {
  QPIK_STEP_DONE = 0,
  QPIK_STEP_NOT_FINITE = 1, /* q or a parameter is NaN or inf */
  QPIK_STEP_EMPTY_BOX = 2,  /* the bounds leave some joint no rate */
  QPIK_STEP_MORE_ROWS = 3,  /* more rows are active than the QPs hold */
  QPIK_STEP_RANK = 4,       /* a lower level's frozen rows changed rank */
  QPIK_STEP_SOLVE = 5,      /* a backend's exit flag other than optimal */
  QPIK_STEP_OUTSIDE = 6     /* an answer outside its bounds or not finite */
};

typedef int (*qpik_casadi_fn)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);

/* one compiled function and its argument, result and work arrays */
typedef struct {
  qpik_casadi_fn function;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
} qpik_piece;

/* DAQP's DAQPResult (include/types.h), read for the answer and the figures */
typedef struct {
  double *x, *lam;
  double fval, soft_slack;
  int exitflag, iter, nodes;
  double solve_time, setup_time;
} qpik_daqp_result;

/* one priority level: its DAQP call (NULL: none yet for its QP's size), its QP's H, g
   and rows l <= Cx <= u (r of them), and, below the top level, the frozen rows Z (m x n),
   which of them are kept (`independent`, its bit mask `mask` against `held_mask`, the
   one the QP was built for, and the kept rows' indices `kept`), the soft hold `held`
   (n x n), the compiled g and the QP's own rows A (kept x n), b and g (held_g); A == Z
   when every row is kept (then the QP reads the compiled g) */
typedef struct {
  qpik_daqp* daqp;
  const double *H, *g, *C, *l, *u;
  const double *Z, *independent, *mask, *held, *compiled_g;
  double *A, *b, *held_g;
  long* kept;
  long r, m, rows;
  double held_mask;
  qpik_daqp** slots; /* a DAQP call for each count of kept rows, or NULL (see qpik_freeze) */
} qpik_level;

typedef struct {
  qpik_piece* pieces; /* the problem, its stages, then the packer (when `count`) */
  qpik_level* levels;
  const double *lb, *ub, *gap, *input_sum;
  const double *count, *capacity; /* the packer's, or NULL */
  const double* const* contacts;  /* each stage's pairs in contact */
  double *dt, *qd_prev, *qd, *x;  /* qd: the answer being built; x: a level's minimiser */
  /* iterations, solve time (s), a level with no freedom (0: none), and the level a change of
     rank stopped the first solve at (0: none; the levels above it stand in qd) */
  double* report;
  double* work;                   /* 3 n^2 + 2 n for qpik_inside_minimiser */
  double *l, *u;                  /* all the general rows' bounds (rows of them), which stages rewrite */
  double *before_l, *before_u, *last; /* rows, rows and n values of scratch */
  long n, pieces_count, levels_count, contacts_count, rows, stages;
  double bound_tol2, same_command;
  int keep_above; /* a lower level's failed solve keeps the answer above it (else a status) */
  int flag;       /* the last DAQP exit flag */
  /* more packed rows than the QPs hold: grow(grow_context) makes room (a larger capacity
     and the levels' QPs of that size) and says whether it could; NULL: a status */
  int (*grow)(void*);
  void* grow_context;
} qpik_step;

/* min(max(x, lb), ub) into qd with the same NaN rule as the compiled projection; whether
   x was finite and within bound_tol2 (squared) of the box */
static double qpik_clamp(const qpik_step* s, const double* x, long j) {
  double v = x[j], lo = s->lb[j], hi = s->ub[j];
  double inside = (v > lo || lo != lo) ? v : lo;
  return (inside < hi || hi != hi) ? inside : hi;
}
static int qpik_project(const qpik_step* s, const double* x) {
  double overshoot = 0.0;
  long j;
  for (j = 0; j < s->n; ++j) {
    double d = x[j] - qpik_clamp(s, x, j);
    overshoot += d * d;
  }
  if (!(overshoot <= s->bound_tol2)) return 0; /* (qd left as it was) */
  for (j = 0; j < s->n; ++j) s->qd[j] = qpik_clamp(s, x, j);
  return 1;
}

/* whether the kept rows are those the level's QP holds */
static int qpik_same_rows(const qpik_level* level) {
  long i, r;
  if (*level->mask != level->held_mask) return 0;
  if (level->m > 52) { /* the mask is exact up to 52 rows; beyond, compare the rows */
    for (i = 0, r = 0; i < level->m; ++i) {
      int kept = r < level->rows && level->kept[r] == i;
      if ((level->independent[i] != 0.0) != kept) return 0;
      r += kept;
    }
  }
  return 1;
}

/* the rows Z_k qd = Z_k qd* (the kept ones) and the hold's g_k - P_k qd* for a lower
   level; the directions left free (0: nothing left for the level), or -1 when the rank
   changed and the level has no DAQP call for every count of rows (`slots`: else the QP
   takes the new rows and the call for their count) */
static long qpik_freeze(const qpik_step* s, qpik_level* level) {
  long n = s->n, i, j, r;
  const double* qd = s->qd;
  if (!qpik_same_rows(level)) {
    if (!level->slots) return -1;
    for (i = 0, r = 0; i < level->m; ++i)
      if (level->independent[i] != 0.0) level->kept[r++] = i;
    level->held_mask = *level->mask;
    level->rows = r;
    level->daqp = level->slots[r];
    /* from its equalities alone, as the Python step's fresh workspace for a new size */
    if (level->daqp->deactivate) level->daqp->deactivate(level->daqp->work);
  }
  if (n == level->rows) return 0;
  if (level->A != level->Z) {
    for (r = 0; r < level->rows; ++r)
      for (j = 0; j < n; ++j) level->A[r * n + j] = level->Z[level->kept[r] * n + j];
    for (i = 0; i < n; ++i) {
      double held = 0.0;
      for (j = 0; j < n; ++j) held += level->held[i * n + j] * qd[j];
      level->held_g[i] = level->compiled_g[i] - held;
    }
  }
  for (r = 0; r < level->rows; ++r) {
    double b = 0.0;
    for (j = 0; j < n; ++j) b += level->A[r * n + j] * qd[j];
    level->b[r] = b;
  }
  return n - level->rows;
}

/* L L^T = H (L lower, row-major, into L, which may be H); whether H is positive definite */
static int qpik_cholesky(long n, const double* H, double* L) {
  long i, j, k;
  for (i = 0; i < n; ++i) {
    for (j = 0; j <= i; ++j) {
      double v = H[i * n + j];
      for (k = 0; k < j; ++k) v -= L[i * n + k] * L[j * n + k];
      if (i == j) {
        if (!(v > 0.0)) return 0;
        L[i * n + i] = sqrt(v);
      } else {
        L[i * n + j] = v / L[j * n + j];
      }
    }
  }
  return 1;
}

/* x = L^-1 x, then, when `both`, x = L^-T x */
static void qpik_triangular(long n, const double* L, double* x, int both) {
  long i, k;
  for (i = 0; i < n; ++i) {
    for (k = 0; k < i; ++k) x[i] -= L[i * n + k] * x[k];
    x[i] /= L[i * n + i];
  }
  if (!both) return;
  for (i = n - 1; i >= 0; --i) {
    for (k = i + 1; k < n; ++k) x[i] -= L[k * n + i] * x[k];
    x[i] /= L[i * n + i];
  }
}

/* The interval of t for which p + t v satisfies lo <= a'(p + t v) <= hi, narrowed into
   [*low, *high]; a row that v leaves (nearly) unchanged, |a'v| <= 1e-12 |a|, does not
   narrow it (p, the answer above, satisfies it already) */
static void qpik_narrow(const double* a, long stride, long n, const double* p, const double* v, double lo,
                        double hi, double* low, double* high) {
  double av = 0.0, ap = 0.0, aa = 0.0, t1, t2;
  long j;
  for (j = 0; j < n; ++j) {
    av += a[j * stride] * v[j];
    ap += a[j * stride] * p[j];
    aa += a[j * stride] * a[j * stride];
  }
  if (!(fabs(av) > 1e-12 * sqrt(aa))) return;
  t1 = (lo - ap) / av;
  t2 = (hi - ap) / av;
  if (av < 0.0) {
    double t = t1;
    t1 = t2;
    t2 = t;
  }
  if (t1 > *low) *low = t1;
  if (t2 < *high) *high = t2;
}

/* The QP of a level whose frozen rows (n - 1 of them, orthonormal: a basis of the levels
   above's rows) leave one direction free: its feasible set is the segment p + t v of the
   line through the answer above p (A p = b) along the unit null vector v of A, t in the
   interval the bounds and rows admit (qpik_narrow), and its minimiser
   t = clamp(-v'(Hp + g) / v'Hv) on it, in closed form where an active-set solve would add
   n - 1 equalities and the binding rows one by one. Whether the segment is not empty
   (0: leave the level to DAQP). */
static int qpik_line_minimiser(const qpik_step* s, const qpik_level* level, double* x) {
  const double *A = level->A, *H = level->H, *p = s->qd;
  long n = s->n, e = level->rows, i, j, pick = 0, pass;
  double *v = s->work, *Hv = v + n, best = 2.0, low = -INFINITY, high = INFINITY, vHv = 0.0, slope = 0.0, t;
  for (j = 0; j < n; ++j) { /* the unit vector farthest from the rows' span */
    double in = 0.0;
    for (i = 0; i < e; ++i) in += A[i * n + j] * A[i * n + j];
    if (in < best) best = in, pick = j;
  }
  for (j = 0; j < n; ++j) v[j] = j == pick ? 1.0 : 0.0;
  for (pass = 0; pass < 2; ++pass) /* Gram-Schmidt against the rows, twice */
    for (i = 0; i < e; ++i) {
      double d = 0.0;
      for (j = 0; j < n; ++j) d += A[i * n + j] * v[j];
      for (j = 0; j < n; ++j) v[j] -= d * A[i * n + j];
    }
  for (j = 0, t = 0.0; j < n; ++j) t += v[j] * v[j];
  if (!(t > 0.25)) return 0; /* (the rows are not orthonormal) */
  for (j = 0, t = sqrt(t); j < n; ++j) v[j] /= t;
  for (i = 0; i < n; ++i) {
    double hv = 0.0;
    for (j = 0; j < n; ++j) hv += H[i * n + j] * v[j];
    Hv[i] = hv;
  }
  for (j = 0; j < n; ++j) {
    vHv += v[j] * Hv[j];
    slope += Hv[j] * p[j] + v[j] * level->g[j]; /* v'(Hp + g), H symmetric */
  }
  if (!(vHv > 0.0)) return 0;
  for (j = 0; j < n; ++j) {
    double unit = 1.0;
    qpik_narrow(&unit, 0, 1, p + j, v + j, s->lb[j], s->ub[j], &low, &high);
  }
  for (i = 0; i < level->r; ++i)
    qpik_narrow(level->C + i * n, 1, n, p, v, level->l[i], level->u[i], &low, &high);
  if (!(low <= high)) return 0;
  t = -slope / vHv;
  t = t < low ? low : (t > high ? high : t);
  for (j = 0; j < n; ++j) x[j] = p[j] + t * v[j];
  return 1;
}

/* The minimiser x of 1/2 x'Hx + g'x subject to the level's equalities Ax = b alone (by
   the range space: x = x0 - H^-1 A' lambda, A H^-1 A' lambda = A x0 - b), when it
   satisfies every bound and row: then it is the QP's minimiser (it minimises over a set
   that holds the QP's), which an active-set solve would reach only after adding the
   equalities one by one. Whether it does (0: leave the level to DAQP). */
static int qpik_inside_minimiser(const qpik_step* s, const qpik_level* level, double* x) {
  const double *A = level->A, *b = level->b;
  long n = s->n, e = level->rows, r = level->r, i, j, k;
  double *L = s->work, *Y = L + n * n, *S = Y + n * n, *t = S + n * n;
  if (e == n - 1) return qpik_line_minimiser(s, level, x);
  if (!qpik_cholesky(n, level->H, L)) return 0;
  for (j = 0; j < n; ++j) x[j] = -level->g[j];
  qpik_triangular(n, L, x, 1);
  if (e) {
    for (i = 0; i < e; ++i) { /* Y's row i: L^-1 a_i */
      for (j = 0; j < n; ++j) Y[i * n + j] = A[i * n + j];
      qpik_triangular(n, L, Y + i * n, 0);
    }
    for (i = 0; i < e; ++i) {
      double v = -b[i];
      for (j = 0; j < n; ++j) v += A[i * n + j] * x[j];
      t[i] = v;
      for (k = 0; k <= i; ++k) {
        double yy = 0.0;
        for (j = 0; j < n; ++j) yy += Y[i * n + j] * Y[k * n + j];
        S[i * e + k] = S[k * e + i] = yy;
      }
    }
    if (!qpik_cholesky(e, S, S)) return 0; /* (in place) */
    qpik_triangular(e, S, t, 1);          /* lambda */
    for (j = 0; j < n; ++j) { /* A' lambda, then H^-1 of it */
      double v = 0.0;
      for (i = 0; i < e; ++i) v += A[i * n + j] * t[i];
      Y[j] = v;
    }
    qpik_triangular(n, L, Y, 1);
    for (j = 0; j < n; ++j) x[j] -= Y[j];
  }
  for (j = 0; j < n; ++j)
    if (!(x[j] >= s->lb[j] && x[j] <= s->ub[j])) return 0;
  for (i = 0; i < r; ++i) {
    double v = 0.0;
    for (j = 0; j < n; ++j) v += level->C[i * n + j] * x[j];
    if (!(v >= level->l[i] && v <= level->u[i])) return 0;
  }
  return 1;
}

/* rows with a pair in contact read the last command: whether the answer moved from it by
   more than same_command in the step */
static int qpik_reads_another_command(const qpik_step* s) {
  double change = 0.0, touching = 0.0;
  long j;
  for (j = 0; j < s->contacts_count; ++j) touching += *s->contacts[j];
  if (!(touching > 0.0)) return 0;
  for (j = 0; j < s->n; ++j) {
    double d = fabs(s->qd[j] - s->qd_prev[j]);
    change = change > d ? change : d;
  }
  return change * s->dt[0] > s->same_command;
}

/* One level's answer into qd, its DAQP figures added to figures[0..1]: its minimiser under
   its equalities alone (the frozen rows below the top level; none at the top: the
   unconstrained minimiser) when that satisfies the rest, which is then the QP's minimiser
   and what an active-set solve would reach only after adding the equalities and finding
   nothing else binds, else DAQP's, projected (the Python step takes the same C first:
   both step alike). A status. */
static int qpik_solve_level(qpik_step* s, long k, double* figures) {
  qpik_level* level = &s->levels[k];
  qpik_daqp_result* result;
  if (qpik_inside_minimiser(s, level, s->x)) {
    qpik_project(s, s->x);
    return QPIK_STEP_DONE;
  }
  if (!level->daqp) return QPIK_STEP_RANK; /* no workspace yet for the level (its size) */
  s->flag = qpik_daqp_run(level->daqp, 1);
  if (s->flag != 1) return QPIK_STEP_SOLVE;
  result = (qpik_daqp_result*)level->daqp->result;
  if (!qpik_project(s, result->x)) return QPIK_STEP_OUTSIDE;
  figures[0] += result->iter;
  figures[1] += result->solve_time;
  return QPIK_STEP_DONE;
}

/* every level in turn (the frozen rows of each lower one at the answer above it) */
static int qpik_solve_levels(qpik_step* s, double* figures) {
  long k;
  s->report[2] = 0.0;
  for (k = 0; k < s->levels_count; ++k) {
    int status;
    if (k) {
      long free = qpik_freeze(s, &s->levels[k]);
      if (free < 0) status = QPIK_STEP_RANK;
      else if (free == 0) {
        s->report[2] = (double)k;
        break;
      } else status = qpik_solve_level(s, k, figures);
    } else status = qpik_solve_level(s, k, figures);
    if (status == QPIK_STEP_RANK) s->report[3] = (double)k;
    if (status != QPIK_STEP_DONE) {
      if (k && s->keep_above) break; /* a lower level's QP is feasible by construction */
      return status;
    }
  }
  return QPIK_STEP_DONE;
}

/* after the packer: whether the QPs hold every packed row (making room when they can, and
   packing again) */
static int qpik_rows_fit(qpik_step* s) {
  qpik_piece* packer = &s->pieces[s->pieces_count - 1];
  if (!(*s->count > *s->capacity)) return 1;
  if (!s->grow || !s->grow(s->grow_context)) return 0;
  packer->function(packer->arg, packer->res, packer->iw, packer->w, 0);
  return 1;
}

/* the stages again, reading the command in qd_prev, each row's bounds the tighter of the
   old and the new, and the rows packed again */
static int qpik_restage(qpik_step* s) {
  long i, k, last = s->count ? s->pieces_count - 1 : s->pieces_count;
  for (i = 0; i < s->rows; ++i) {
    s->before_l[i] = s->l[i];
    s->before_u[i] = s->u[i];
  }
  for (k = 1; k <= s->stages; ++k) {
    qpik_piece* p = &s->pieces[k];
    if (p->function(p->arg, p->res, p->iw, p->w, 0)) return QPIK_STEP_NOT_FINITE;
  }
  for (i = 0; i < s->rows; ++i) {
    if (!(s->l[i] >= s->before_l[i])) s->l[i] = s->before_l[i];
    if (!(s->u[i] <= s->before_u[i])) s->u[i] = s->before_u[i];
  }
  if (last < s->pieces_count) {
    qpik_piece* p = &s->pieces[last];
    p->function(p->arg, p->res, p->iw, p->w, 0);
    if (!qpik_rows_fit(s)) return QPIK_STEP_MORE_ROWS;
  }
  return QPIK_STEP_DONE;
}

/* Rows with a pair in contact read the last command to correct their linearisation at
   second order: while the answer differs from it, evaluate them at the answer and solve
   again, at most 3 times (as the Python step's _settle_rows). A status; on failure the
   last command is put back. */
static int qpik_settle(qpik_step* s, double* figures) {
  long pass, j, n = s->n;
  int status = QPIK_STEP_DONE;
  for (j = 0; j < n; ++j) s->last[j] = s->qd_prev[j];
  for (pass = 0; pass < 3; ++pass) {
    for (j = 0; j < n; ++j) s->qd_prev[j] = s->qd[j];
    status = qpik_restage(s);
    if (status == QPIK_STEP_DONE) status = qpik_solve_levels(s, figures);
    if (status != QPIK_STEP_DONE || !qpik_reads_another_command(s)) break;
  }
  if (status != QPIK_STEP_DONE)
    for (j = 0; j < n; ++j) s->qd_prev[j] = s->last[j];
  return status;
}

int qpik_step_run(qpik_step* s) {
  long k, j;
  int status;
  double figures[2] = {0.0, 0.0};
  for (k = 0; k < s->pieces_count; ++k) {
    qpik_piece* p = &s->pieces[k];
    if (p->function(p->arg, p->res, p->iw, p->w, 0)) return QPIK_STEP_NOT_FINITE;
  }
  if (!isfinite(*s->input_sum)) return QPIK_STEP_NOT_FINITE;
  if (*s->gap > 0.0) return QPIK_STEP_EMPTY_BOX;
  if (s->count && !qpik_rows_fit(s)) return QPIK_STEP_MORE_ROWS;
  s->report[3] = 0.0;
  status = qpik_solve_levels(s, figures);
  if (status == QPIK_STEP_RANK) { /* the levels above it stand: the caller goes on from there */
    s->report[0] = figures[0];
    s->report[1] = figures[1];
    return status;
  }
  if (status == QPIK_STEP_DONE && s->contacts_count && qpik_reads_another_command(s)) {
    status = qpik_settle(s, figures);
    s->report[3] = 0.0; /* (a settling pass is done again whole) */
  }
  if (status != QPIK_STEP_DONE) return status;
  for (j = 0; j < s->n; ++j) s->qd_prev[j] = s->qd[j];
  s->report[0] = figures[0];
  s->report[1] = figures[1];
  return QPIK_STEP_DONE;
}

/* The lower levels' arithmetic for the Python step (qpik/controller.py), so that both
   steps compute it alike: level k's frozen rows at the answer in qd (its QP already
   sized for them), and its minimiser under them into x when that lies inside. */
CASADI_SYMBOL_EXPORT long qpik_level_freeze(qpik_step* s, long k) { return qpik_freeze(s, &s->levels[k]); }
CASADI_SYMBOL_EXPORT int qpik_level_minimiser(qpik_step* s, long k) {
  return qpik_inside_minimiser(s, &s->levels[k], s->x);
}

/* the step as a function of CasADi's C interface: input the address of a qpik_step (as a
   double: exact below 2^53), output the status */
CASADI_SYMBOL_EXPORT int qpik_native_step(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                                          casadi_real* w, int mem) {
  (void)iw; (void)w; (void)mem;
  res[0][0] = qpik_step_run((qpik_step*)(uintptr_t)arg[0][0]);
  return 0;
}
CASADI_SYMBOL_EXPORT int qpik_native_step_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                                        casadi_int* sz_w) {
  *sz_arg = 1; *sz_res = 1; *sz_iw = 0; *sz_w = 0;
  return 0;
}
