/* qpik's packing of a QP's active rows (see qpik/active_rows.py). The row count ROWS,
   the row length N and the function's name QPIK_PACK and QPIK_PACK_WORK are #defines
   written before this file. */
#include <math.h>
/* inputs C (ROWS x N, row-major), l, u, capacity; outputs Cp (MOST x N), lp, up, index,
   count. Copy the rows of (C, l, u) with a finite bound into (Cp, lp, up), in order, at
   most `capacity` of them, and their indices into `index`; switch the rest of the first
   `capacity` rows off; `count`: how many rows are active (more than `capacity`: grow,
   repeat). */
CASADI_SYMBOL_EXPORT int QPIK_PACK(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                                 casadi_real* w, int mem) {
  const casadi_real *C = arg[0], *l = arg[1], *u = arg[2];
  const long capacity = (long)arg[3][0];
  casadi_real *Cp = res[0], *lp = res[1], *up = res[2], *index = res[3];
  long m = 0, i, j;
  (void)iw; (void)w; (void)mem;
  for (i = 0; i < ROWS; ++i) {
    if (l[i] > -INFINITY || u[i] < INFINITY) {
      if (m < capacity) {
        for (j = 0; j < N; ++j) Cp[m * N + j] = C[i * N + j];
        lp[m] = l[i];
        up[m] = u[i];
        index[m] = (casadi_real)i;
      }
      ++m;
    }
  }
  for (i = m; i < capacity; ++i) {
    for (j = 0; j < N; ++j) Cp[i * N + j] = 0.0;
    lp[i] = -INFINITY;
    up[i] = INFINITY;
  }
  res[4][0] = (casadi_real)m;
  return 0;
}
CASADI_SYMBOL_EXPORT int QPIK_PACK_WORK(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                                      casadi_int* sz_w) {
  *sz_arg = 4; *sz_res = 5; *sz_iw = 0; *sz_w = 0;
  return 0;
}
