/* qpik's box-bounded LQ solver for the MPC horizon: projected Newton with a Riccati
   recursion (the method and its return codes: qpik/mpc/riccati.py), and the test of
   whether the horizon's other rows are implied by the input bounds. Compiled and loaded
   by qpik.mpc.riccati through qpik.compiled.shared_library. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* A and B are mostly zero (an integrator chain): they are used by their nonzeros,
   column by column (m, value) */
typedef struct {
  int N, nz, nu;
  const double *Q, *q, *R, *r, *z0, *lo, *hi;
  int *Ac, *Ar, *Bc, *Br; /* column starts, rows */
  double *Av, *Bv;
} Problem;

static void sparse_columns(int rows, int cols, const double* M, int* start, int* row, double* value) {
  int k = 0;
  for (int j = 0; j < cols; ++j) {
    start[j] = k;
    for (int i = 0; i < rows; ++i)
      if (M[i * cols + j] != 0.0) { row[k] = i; value[k] = M[i * cols + j]; ++k; }
  }
  start[cols] = k;
}

/* y = A x + B w */
static void step(const Problem* p, const double* x, const double* w, double* y) {
  memset(y, 0, sizeof(double) * p->nz);
  for (int j = 0; j < p->nz; ++j)
    for (int e = p->Ac[j]; e < p->Ac[j + 1]; ++e) y[p->Ar[e]] += p->Av[e] * x[j];
  for (int j = 0; j < p->nu; ++j)
    for (int e = p->Bc[j]; e < p->Bc[j + 1]; ++e) y[p->Br[e]] += p->Bv[e] * w[j];
}

static double rollout(const Problem* p, const double* w, double* z) {
  int N = p->N, nz = p->nz, nu = p->nu;
  double J = 0.0;
  memcpy(z, p->z0, sizeof(double) * nz);
  for (int k = 0; k < N; ++k) {
    const double* wk = w + k * nu;
    double* zn = z + (k + 1) * nz;
    step(p, z + k * nz, wk, zn);
    const double *Q = p->Q + (long)k * nz * nz, *q = p->q + (long)k * nz;
    const double *R = p->R + (long)k * nu * nu, *r = p->r + (long)k * nu;
    for (int i = 0; i < nz; ++i) {
      double v = 0.0;
      for (int j = 0; j < nz; ++j) v += Q[i * nz + j] * zn[j];
      J += zn[i] * (0.5 * v + q[i]);
    }
    for (int i = 0; i < nu; ++i) {
      double v = 0.0;
      for (int j = 0; j < nu; ++j) v += R[i * nu + j] * wk[j];
      J += wk[i] * (0.5 * v + r[i]);
    }
  }
  return J;
}

/* gradient of the cost in w at the rollout z (adjoint pass) */
static void gradient(const Problem* p, const double* w, const double* z, double* g, double* lam,
                     double* next) {
  int N = p->N, nz = p->nz, nu = p->nu;
  memset(next, 0, sizeof(double) * nz);
  for (int k = N - 1; k >= 0; --k) {
    const double* zn = z + (k + 1) * nz;
    const double *Q = p->Q + (long)k * nz * nz, *q = p->q + (long)k * nz;
    for (int i = 0; i < nz; ++i) { /* lam = Q z + q + A^T next */
      double v = q[i];
      for (int j = 0; j < nz; ++j) v += Q[i * nz + j] * zn[j];
      for (int e = p->Ac[i]; e < p->Ac[i + 1]; ++e) v += p->Av[e] * next[p->Ar[e]];
      lam[i] = v;
    }
    const double *R = p->R + (long)k * nu * nu, *r = p->r + (long)k * nu, *wk = w + k * nu;
    for (int i = 0; i < nu; ++i) { /* g = R w + r + B^T lam */
      double v = r[i];
      for (int j = 0; j < nu; ++j) v += R[i * nu + j] * wk[j];
      for (int e = p->Bc[i]; e < p->Bc[i + 1]; ++e) v += p->Bv[e] * lam[p->Br[e]];
      g[k * nu + i] = v;
    }
    memcpy(next, lam, sizeof(double) * nz);
  }
}

static int cholesky(int n, double* L) { /* in place, lower; 0 on success */
  for (int j = 0; j < n; ++j) {
    double d = L[j * n + j];
    for (int k = 0; k < j; ++k) d -= L[j * n + k] * L[j * n + k];
    if (!(d > 0.0)) return 1;
    d = sqrt(d);
    L[j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double v = L[i * n + j];
      for (int k = 0; k < j; ++k) v -= L[i * n + k] * L[j * n + k];
      L[i * n + j] = v / d;
    }
  }
  return 0;
}

/* L L^T X = B for the m columns of X (n x m, row-major), B given in X; d = 1 / diag(L) */
static void chol_solve(int n, int m, const double* L, const double* d, double* X) {
  for (int i = 0; i < n; ++i) {
    double* Xi = X + i * m;
    for (int k = 0; k < i; ++k) {
      double l = L[i * n + k];
      const double* Xk = X + k * m;
      for (int c = 0; c < m; ++c) Xi[c] -= l * Xk[c];
    }
    for (int c = 0; c < m; ++c) Xi[c] *= d[i];
  }
  for (int i = n - 1; i >= 0; --i) {
    double* Xi = X + i * m;
    for (int k = i + 1; k < n; ++k) {
      double l = L[k * n + i];
      const double* Xk = X + k * m;
      for (int c = 0; c < m; ++c) Xi[c] -= l * Xk[c];
    }
    for (int c = 0; c < m; ++c) Xi[c] *= d[i];
  }
}

/* The scratch space of one Newton step (carved from the caller's work array): the
   feedback K (N x nu x nz) and offsets kappa (N x nu) of every stage, the value function
   P, s, and one stage's P A, P B, H = R + B^T P B, G = B^T P A, h = B^T s + r, Cholesky
   factor and right-hand sides. */
typedef struct {
  double *K, *kap, *P, *s, *PA, *PB, *H, *G, *h, *L, *Pn, *sn, *diag, *col;
  int idx[64]; /* the free inputs of the stage */
  int f;       /* how many */
} Riccati;

static Riccati riccati_workspace(const Problem* p, double* work) {
  int N = p->N, nz = p->nz, nu = p->nu;
  Riccati c;
  c.K = work; c.kap = c.K + (long)N * nu * nz;
  c.P = c.kap + (long)N * nu; c.s = c.P + nz * nz; c.PA = c.s + nz; c.PB = c.PA + nz * nz;
  c.H = c.PB + nz * nu; c.G = c.H + nu * nu; c.h = c.G + nu * nz; c.L = c.h + nu;
  c.Pn = c.L + nu * nu; c.sn = c.Pn + nz * nz;
  c.diag = c.sn + nz; c.col = c.diag + nu; /* col: nu x (nz + 1) */
  c.f = 0;
  return c;
}

/* stage k's P A, P B, H, G and h from the value function P, s of stage k + 1 */
static void stage_terms(const Problem* p, int k, Riccati* c) {
  int nz = p->nz, nu = p->nu;
  const double *R = p->R + (long)k * nu * nu, *r = p->r + (long)k * nu;
  for (int i = 0; i < nz; ++i) { /* PA = P A, PB = P B */
    const double* Pi = c->P + i * nz;
    for (int j = 0; j < nz; ++j) {
      double v = 0.0;
      for (int e = p->Ac[j]; e < p->Ac[j + 1]; ++e) v += Pi[p->Ar[e]] * p->Av[e];
      c->PA[i * nz + j] = v;
    }
    for (int j = 0; j < nu; ++j) {
      double v = 0.0;
      for (int e = p->Bc[j]; e < p->Bc[j + 1]; ++e) v += Pi[p->Br[e]] * p->Bv[e];
      c->PB[i * nu + j] = v;
    }
  }
  for (int i = 0; i < nu; ++i) { /* H = R + B^T P B, G = B^T P A, h = B^T s + r */
    for (int j = 0; j < nu; ++j) {
      double v = R[i * nu + j];
      for (int e = p->Bc[i]; e < p->Bc[i + 1]; ++e) v += p->Bv[e] * c->PB[p->Br[e] * nu + j];
      c->H[i * nu + j] = v;
    }
    for (int j = 0; j < nz; ++j) {
      double v = 0.0;
      for (int e = p->Bc[i]; e < p->Bc[i + 1]; ++e) v += p->Bv[e] * c->PA[p->Br[e] * nz + j];
      c->G[i * nz + j] = v;
    }
    double v = r[i];
    for (int e = p->Bc[i]; e < p->Bc[i + 1]; ++e) v += p->Bv[e] * c->s[p->Br[e]];
    c->h[i] = v;
  }
}

/* stage k's feedback w = K z + kappa: on the free inputs, the minimiser of the stage's
   quadratic (a Cholesky solve with H_FF); on the held ones K = 0, kappa = w. 1 when H_FF
   is not positive definite. */
static int stage_feedback(const Problem* p, int k, const int* free_, const double* wk, Riccati* c) {
  int nz = p->nz, nu = p->nu;
  double *Kt = c->K + (long)k * nu * nz, *kt = c->kap + (long)k * nu;
  int f = 0;
  for (int i = 0; i < nu; ++i) if (free_[k * nu + i]) c->idx[f++] = i;
  c->f = f;
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nz; ++j) Kt[i * nz + j] = 0.0;
    kt[i] = free_[k * nu + i] ? 0.0 : wk[i];
  }
  if (f == 0) return 0;
  for (int a = 0; a < f; ++a)
    for (int b = 0; b < f; ++b) c->L[a * f + b] = c->H[c->idx[a] * nu + c->idx[b]];
  if (cholesky(f, c->L)) return 1;
  for (int a = 0; a < f; ++a) c->diag[a] = 1.0 / c->L[a * f + a];
  int m = nz + 1; /* right-hand sides: the columns of -G_F, then the constant */
  for (int a = 0; a < f; ++a) {
    int i = c->idx[a];
    double* X = c->col + a * m;
    for (int j = 0; j < nz; ++j) X[j] = -c->G[i * nz + j];
    double v = c->h[i];
    for (int b = 0; b < nu; ++b) if (!free_[k * nu + b]) v += c->H[i * nu + b] * wk[b];
    X[nz] = -v;
  }
  chol_solve(f, m, c->L, c->diag, c->col);
  for (int a = 0; a < f; ++a) {
    memcpy(Kt + c->idx[a] * nz, c->col + a * m, sizeof(double) * nz);
    kt[c->idx[a]] = c->col[a * m + nz];
  }
  return 0;
}

/* the value function of stage k (k >= 1) from stage k's terms and feedback:
   P = Q + A^T P A + G^T K (symmetrised), s = q + A^T s + G^T kappa */
static void value_function(const Problem* p, int k, Riccati* c) {
  int nz = p->nz, nu = p->nu, f = c->f;
  const double *Kt = c->K + (long)k * nu * nz, *kt = c->kap + (long)k * nu;
  const double *Q = p->Q + (long)(k - 1) * nz * nz, *q = p->q + (long)(k - 1) * nz;
  for (int i = 0; i < nz; ++i) {
    double* Pi = c->Pn + i * nz;
    memcpy(Pi, Q + i * nz, sizeof(double) * nz);
    for (int e = p->Ac[i]; e < p->Ac[i + 1]; ++e) {
      double a = p->Av[e];
      const double* row = c->PA + p->Ar[e] * nz;
      for (int j = 0; j < nz; ++j) Pi[j] += a * row[j];
    }
    for (int a = 0; a < f; ++a) {
      double g = c->G[c->idx[a] * nz + i];
      const double* row = Kt + c->idx[a] * nz;
      for (int j = 0; j < nz; ++j) Pi[j] += g * row[j];
    }
    double v = q[i];
    for (int e = p->Ac[i]; e < p->Ac[i + 1]; ++e) v += p->Av[e] * c->s[p->Ar[e]];
    for (int m = 0; m < nu; ++m) v += c->G[m * nz + i] * kt[m];
    c->sn[i] = v;
  }
  for (int i = 0; i < nz; ++i)
    for (int j = 0; j < nz; ++j) c->P[i * nz + j] = 0.5 * (c->Pn[i * nz + j] + c->Pn[j * nz + i]);
  memcpy(c->s, c->sn, sizeof(double) * nz);
}

/* minimiser over the free inputs (free[k*nu+i]), the others held at w; result in wn.
   With w = K z + kappa (K zero and kappa = w on the held inputs), the free rows of
   H K + G and H kappa + h vanish, so the value function is
   P = Q + A^T P A + G^T K,  s = q + A^T s + G^T kappa: backward for the feedback of
   every stage, then forward for the rollout. */
static int newton(const Problem* p, const int* free_, const double* w, double* wn, double* zbuf,
                  double* work) {
  int N = p->N, nz = p->nz, nu = p->nu;
  Riccati c = riccati_workspace(p, work);
  memcpy(c.P, p->Q + (long)(N - 1) * nz * nz, sizeof(double) * nz * nz);
  memcpy(c.s, p->q + (long)(N - 1) * nz, sizeof(double) * nz);
  for (int k = N - 1; k >= 0; --k) {
    stage_terms(p, k, &c);
    if (stage_feedback(p, k, free_, w + k * nu, &c)) return 1;
    if (k > 0) value_function(p, k, &c);
  }
  memcpy(zbuf, p->z0, sizeof(double) * nz); /* forward */
  for (int k = 0; k < N; ++k) {
    const double *Kt = c.K + (long)k * nu * nz, *kt = c.kap + (long)k * nu, *zk = zbuf + k * nz;
    double* wk = wn + k * nu;
    for (int i = 0; i < nu; ++i) {
      double v = kt[i];
      for (int j = 0; j < nz; ++j) v += Kt[i * nz + j] * zk[j];
      wk[i] = v;
    }
    step(p, zk, wk, zbuf + (k + 1) * nz);
  }
  return 0;
}

static double clip(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* the largest entry of the projected gradient |w - clip(w - g)|, and in `scale` the
   largest |g| (at least 1) that the stopping test compares it with */
static double projected_gradient(long nw, const double* w, const double* g, const double* lo,
                                 const double* hi, double* scale) {
  double pg = 0.0;
  *scale = 1.0;
  for (long i = 0; i < nw; ++i) {
    double d = fabs(w[i] - clip(w[i] - g[i], lo[i], hi[i]));
    if (d > pg) pg = d;
    if (fabs(g[i]) > *scale) *scale = fabs(g[i]);
  }
  return pg;
}

/* the free inputs: not within eps of a bound that the gradient pushes them against, and
   not fixed by equal bounds */
static void working_set(long nw, const double* w, const double* g, const double* lo, const double* hi,
                        double eps, int* free_) {
  for (long i = 0; i < nw; ++i) {
    int held = (w[i] <= lo[i] + eps && g[i] > 0.0) || (w[i] >= hi[i] - eps && g[i] < 0.0) || lo[i] >= hi[i];
    free_[i] = !held;
  }
}

/* Armijo's projected line search from w (cost J, gradient g) towards the Newton point wn:
   the accepted point in wt (its rollout in zt), or 0 when none in 40 halvings */
static int line_search(const Problem* p, const double* w, const double* wn, const double* g, double J,
                       double* wt, double* zt) {
  long nw = (long)p->N * p->nu;
  double alpha = 1.0;
  for (int ls = 0; ls < 40; ++ls) {
    double slope = 0.0;
    for (long i = 0; i < nw; ++i) {
      wt[i] = clip(w[i] + alpha * (wn[i] - w[i]), p->lo[i], p->hi[i]);
      slope += g[i] * (wt[i] - w[i]);
    }
    double Jt = rollout(p, wt, zt);
    if (Jt <= J + 1e-4 * slope || (slope >= 0.0 && Jt <= J)) return 1;
    alpha *= 0.5;
  }
  return 0;
}

long qpik_box_lq(int N, int nz, int nu, const double* A, const double* B, const double* Q, const double* q,
                 const double* R, const double* r, const double* z0, const double* lo, const double* hi,
                 double* w, double* z, double* cost, int max_iter, double tol, double crowded) {
  if (nu > 64) return -2;
  long nw = (long)N * nu;
  long newton_size = nw * nz + nw + 4 * nz * nz + 3 * nz * nu + 3 * nu * nu + 4 * nz + 4 * nu;
  long size = newton_size
              + 3 * nw + (N + 1) * nz + 2 * nz /* g, wn, wt, zt, lam, next */
              + nz * nz + nz * nu /* A, B values */;
  double* work = (double*)malloc(sizeof(double) * size);
  int* ints = (int*)malloc(sizeof(int) * (nw + 2 * (nz + nu + 2) + nz * nz + nz * nu));
  if (!work || !ints) { free(work); free(ints); return -3; }
  double* g = work + newton_size;
  double *wn = g + nw, *wt = wn + nw, *zt = wt + nw, *lam = zt + (N + 1) * nz, *next = lam + nz;
  double *Av = next + nz, *Bv = Av + nz * nz;
  int *free_ = ints, *Ac = free_ + nw, *Bc = Ac + nz + 1, *Ar = Bc + nu + 1, *Br = Ar + nz * nz;
  sparse_columns(nz, nz, A, Ac, Ar, Av);
  sparse_columns(nz, nu, B, Bc, Br, Bv);
  Problem p = {N, nz, nu, Q, q, R, r, z0, lo, hi, Ac, Ar, Bc, Br, Av, Bv};
  long held = 0;
  for (long i = 0; i < nw; ++i) {
    w[i] = clip(w[i], lo[i], hi[i]);
    held += w[i] <= lo[i] + 1e-9 || w[i] >= hi[i] - 1e-9;
  }
  long result = held > crowded * nw ? -4 : -1;
  if (result == -4) max_iter = 0;
  for (int it = 0; it < max_iter; ++it) {
    double J = rollout(&p, w, z), scale;
    gradient(&p, w, z, g, lam, next);
    double pg = projected_gradient(nw, w, g, lo, hi, &scale);
    if (pg <= tol * scale) { result = it; break; }
    working_set(nw, w, g, lo, hi, pg < 1e-6 ? pg : 1e-6, free_);
    if (newton(&p, free_, w, wn, zt, work)) break;
    if (!line_search(&p, w, wn, g, J, wt, zt)) break;
    memcpy(w, wt, sizeof(double) * nw);
  }
  *cost = rollout(&p, w, z);
  free(work);
  free(ints);
  return result;
}

/* Whether the rows of the horizon other than the input bounds (rates, positions, stopping
   room) hold for every input sequence within the bounds; see HorizonLQ.implied. */
int qpik_box_implied(int n, int N, double dt, int braked, const double* lo, const double* hi, const double* v,
                     const double* a, const double* stop, const double* q0, const double* prev) {
  for (int j = 0; j < n; ++j) {
    double low = fmin(lo[j] - q0[j], 0.0), high = fmax(hi[j] - q0[j], 0.0);
    if (!braked) {
      double reach = N * dt * v[j];
      if (-reach < low || reach > high) return 0;
      continue;
    }
    if (fabs(prev[j]) + N * a[j] * dt > v[j]) return 0;
    int ks[2] = {1, N};
    for (int c = 0; c < 2; ++c) {
      double k = ks[c], spread = a[j] * dt * dt * k * (k + 1) / 2, drift = dt * k * prev[j];
      if (drift - spread < low || drift + spread > high) return 0;
    }
    double spread = a[j] * dt * dt * N * (N + 1) / 2 + stop[j] * N * a[j] * dt;
    double end = dt * N * prev[j] + stop[j] * prev[j];
    if (end - spread < low || end + spread > high) return 0;
  }
  return 1;
}
