/* One IK attempt's whole loop (see qpik/ik/attempt_loop.py): the loop of
   qpik.ik.iteration's Python attempt written once more in C, with the same tests in the
   same order (converged, then out of iterations, stalled or past the deadline), so both
   give the same q bit for bit. The iteration it calls is CasADi's generated code,
   compiled in the same unit. What differs from one model to the next comes from #defines
   written before this file:

   sizes    NQ joints; SZ_ARG, SZ_RES, SZ_IW, SZ_W the iteration's work sizes
   name     ITERATION, the iteration's generated function (inputs q, T, lo, hi, mu;
            outputs q, mu, p, R, step, rigid)
   offsets  Q, TARGET, LO, HI, MU, SETTINGS, OUT: where each part of the workspace starts
            in io (the layout of qpik.ik.attempt_loop.Workspace)
   rigid    RIGID2, the square of the tolerance within which the target is a rigid
            transform

   The deadline is a time.perf_counter value: on Linux both read CLOCK_MONOTONIC. */
#include <math.h>
#include <time.h>

static double qpik_now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Iterate from io[Q..] (clipped to the limits, then overwritten with the attempt's end)
   until the errors are within tol, or max_iterations steps were taken, or the step fell
   below stalled, or the clock passed deadline; io holds the layout of Workspace.
   Returns the number of steps, -1 when the start is not finite, -2 when the target is not
   a rigid transform (the iteration's own check, on its first call). */
long qpik_ik_attempt(double* io) {
  double* q = io + Q;
  double* settings = io + SETTINGS;
  double* out = io + OUT;
  const double tol = settings[0], stalled = settings[1], deadline = settings[3];
  const long max_iterations = (long)settings[2];
  casadi_real mu_next, p, R, size, rigid, q_next[NQ];
  const casadi_real* arg[SZ_ARG + 1];
  casadi_real* res[SZ_RES + 1];
  casadi_int iw[SZ_IW + 1];
  casadi_real w[SZ_W + 1];
  arg[0] = q; arg[1] = io + TARGET; arg[2] = io + LO; arg[3] = io + HI; arg[4] = io + MU;
  res[0] = q_next; res[1] = &mu_next; res[2] = &p; res[3] = &R; res[4] = &size; res[5] = &rigid;
  for (long i = 0; i < NQ; ++i) {
    if (!isfinite(q[i])) return -1;
    q[i] = fmin(fmax(q[i], io[LO + i]), io[HI + i]);
  }
  io[MU] = 1.0;
  long k = 0;
  for (;;) {
    ITERATION(arg, res, iw, w, 0);
    if (k == 0 && !(rigid <= RIGID2)) return -2;  /* the target is no rigid transform */
    out[0] = p; out[1] = R;
    if (p <= tol && R <= tol) { out[2] = 1.0; return k; }
    ++k;
    if (k > max_iterations || size < stalled || qpik_now() > deadline) { out[2] = 0.0; return k - 1; }
    for (long i = 0; i < NQ; ++i) q[i] = q_next[i];
    io[MU] = mu_next;
  }
}
