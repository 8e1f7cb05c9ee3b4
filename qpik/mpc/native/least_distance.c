/* The factor of the MPC's least-distance form (qpik/mpc/least_distance.py).

   For the symmetric positive definite h (n x n, row-major): its Cholesky factor l
   (h = l l^T, lower, row-major; the strict upper part is not written) and t = l^{-T}
   (upper, row-major), row j of t being the solution of l x = e_j. Inner loops run
   along rows (contiguous), so a compiler vectorises them; one thread, whatever BLAS the
   process has. Returns 0, or -1 when h is not positive definite. */
#include <math.h>

int qpik_ldp_factor(int n, const double* h, double* l, double* t) {
  int i, j, k;
  for (i = 0; i < n; ++i) {
    const double* li = l + (long)i * n;
    for (j = 0; j <= i; ++j) {
      const double* lj = l + (long)j * n;
      double s = h[(long)i * n + j];
      for (k = 0; k < j; ++k) s -= li[k] * lj[k];
      if (i == j) {
        if (!(s > 0.0)) return -1;
        l[(long)i * n + i] = sqrt(s);
      } else {
        l[(long)i * n + j] = s / lj[j];
      }
    }
  }
  for (j = 0; j < n; ++j) {
    double* x = t + (long)j * n;
    for (i = 0; i < j; ++i) x[i] = 0.0;
    x[j] = 1.0 / l[(long)j * n + j];
    for (i = j + 1; i < n; ++i) {
      const double* li = l + (long)i * n;
      double s = 0.0;
      for (k = j; k < i; ++k) s += li[k] * x[k];
      x[i] = -s / li[i];
    }
  }
  return 0;
}

/* out = c t for count rows c (count x n, row-major) and the upper triangular t = l^{-T}
   (n x n, row-major): each row a sum of t's rows weighted by its nonzero entries (rows of
   collision pairs and bound pieces touch few inputs). One thread, as above. */
void qpik_ldp_times(int count, int n, const double* c, const double* t, double* out) {
  int i, j, k;
  for (i = 0; i < count; ++i) {
    const double* ci = c + (long)i * n;
    double* o = out + (long)i * n;
    for (j = 0; j < n; ++j) o[j] = 0.0;
    for (k = 0; k < n; ++k) {
      const double v = ci[k];
      const double* tk = t + (long)k * n;
      if (v == 0.0) continue;
      for (j = k; j < n; ++j) o[j] += v * tk[j];
    }
  }
}

/* x = t y for the upper triangular t (n x n, row-major): the inputs of a solution y. */
void qpik_ldp_inputs(int n, const double* t, const double* y, double* x) {
  int i, j;
  for (i = 0; i < n; ++i) {
    const double* ti = t + (long)i * n;
    double s = 0.0;
    for (j = i; j < n; ++j) s += ti[j] * y[j];
    x[i] = s;
  }
}
