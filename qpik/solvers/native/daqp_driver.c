/* qpik's driver of DAQP: stacks a QP's bounds and rows into the buffers DAQP reads and
   solves, in one call (see qpik/solvers/daqp_native.py). DAQP's own functions arrive as
   addresses in the qpik_daqp struct, so nothing links against DAQP; the struct's layout
   is mirrored by daqp_native._Call. */
#include <stdint.h>
#include <string.h>
typedef int (*qpik_update_fn)(int, void*, void*);
typedef void (*qpik_solve_fn)(void*, void*);
typedef void (*qpik_deactivate_fn)(void*);
typedef struct {
  qpik_update_fn update; qpik_solve_fn solve; void* work; void* problem; void* result;
  const double *lb, *ub, *C, *l, *u, *A, *b;
  double *lower, *upper, *rows; /* rows: the stack of C and A, or NULL when one is empty */
  const int* exitflag; /* the result's */
  long n, r, e; int mask;
  qpik_deactivate_fn deactivate; /* DAQP's daqp_deactivate_constraints */
  double* pivot_tol;             /* the workspace's settings' (NULL: not known) */
} qpik_daqp;

/* Stack the bounds (simple bounds, then rows with infinite bounds as +-1e30, then the
   equalities) and, with both kinds of rows, the rows; then, when `solve`, refresh DAQP's
   factorisation and solve; a solve that cycles is solved again from the equalities alone
   (a cold start) with a coarser pivot tolerance (1e-4 for DAQP's 1e-8), at which rows that
   nearly repeat others, as collision rows of neighbouring pieces do, are pivoted out
   instead of cycling, or found infeasible. Returns DAQP's update flag when negative, else
   the solve's exit flag (0 without `solve`). */
int qpik_daqp_run(qpik_daqp* s, int solve) {
  long n = s->n, r = s->r, e = s->e, i;
  memcpy(s->lower, s->lb, n * sizeof(double));
  memcpy(s->upper, s->ub, n * sizeof(double));
  for (i = 0; i < r; ++i) {
    s->lower[n + i] = s->l[i] > -1e30 ? s->l[i] : -1e30;
    s->upper[n + i] = s->u[i] < 1e30 ? s->u[i] : 1e30;
  }
  for (i = 0; i < e; ++i) s->lower[n + r + i] = s->upper[n + r + i] = s->b[i];
  if (s->rows) {
    memcpy(s->rows, s->C, r * n * sizeof(double));
    memcpy(s->rows + r * n, s->A, e * n * sizeof(double));
  }
  if (solve) {
    int flag = s->update(s->mask, s->work, s->problem);
    if (flag < 0) return flag;
    s->solve(s->result, s->work);
    if (*s->exitflag == -2 && s->deactivate) { /* DAQP_EXIT_CYCLE */
      double pivot = s->pivot_tol ? *s->pivot_tol : 0.0;
      if (s->pivot_tol) *s->pivot_tol = 1e-4;
      s->deactivate(s->work);
      flag = s->update(s->mask, s->work, s->problem);
      if (flag >= 0) s->solve(s->result, s->work);
      if (s->pivot_tol) *s->pivot_tol = pivot;
      if (flag < 0) return flag;
    }
    return *s->exitflag;
  }
  return 0;
}

/* The same update and solve as a function of CasADi's C interface: input the address of
   a qpik_daqp (as a double: exact below 2^53), output the exit flag. Called through a
   CasADi buffer, as the compiled problems are, it costs less than a ctypes call. */
CASADI_SYMBOL_EXPORT int qpik_daqp_solve(const casadi_real** arg, casadi_real** res,
                                         casadi_int* iw, casadi_real* w, int mem) {
  (void)iw; (void)w; (void)mem;
  res[0][0] = qpik_daqp_run((qpik_daqp*)(uintptr_t)arg[0][0], 1);
  return 0;
}
CASADI_SYMBOL_EXPORT int qpik_daqp_solve_work(casadi_int* sz_arg, casadi_int* sz_res,
                                              casadi_int* sz_iw, casadi_int* sz_w) {
  *sz_arg = 1; *sz_res = 1; *sz_iw = 0; *sz_w = 0;
  return 0;
}
