/* Times an exported qpik controller's step from C (benchmarks/export.py builds it with the
   library's header given by -include and its name by -DNAME). Arguments: steps, the
   owner and parameter set before every step from a file of rows of doubles (row k mod
   rows at step k), the row size, the file, the joint count n and q0 (n values). The arm
   follows its commands (q += dt qd, dt = 10 ms). After every step the same clock times a
   fixed chain of arithmetic (no memory, no calls) of about a step's length: what the
   machine itself adds to a run of that length (preemption, interrupts), in the same run.
   Prints the median, p99 and worst step in microseconds, the last status, then the
   arithmetic's median, p99 and worst. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define CAT2(a, b) a##_##b
#define CAT(a, b) CAT2(a, b)
#define CALL(x) CAT(NAME, x)

static int by_value(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

/* a dependent chain of multiply-adds: the same work every call, nothing to wait on */
static double arithmetic(double x, long count) {
  volatile double seed = x;
  double y = seed;
  long i;
  for (i = 0; i < count; ++i) y = y * 0.999999 + 1e-6;
  return y;
}

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char** argv) {
  long steps, size, n, rows, k, j;
  double q[64], qd[64], *values, *times, *reference, sink = 0.0;
  int status = 0;
  FILE* file;
  CAT(NAME, workspace) * ws;
  if (argc < 8) return 2;
  steps = atol(argv[1]);
  size = atol(argv[4]);
  n = atol(argv[6]);
  if (n <= 0 || n > 64 || argc < 7 + n || size <= 0) return 2;
  for (j = 0; j < n; ++j) q[j] = atof(argv[7 + j]);
  file = fopen(argv[5], "rb");
  if (!file) return 2;
  fseek(file, 0, SEEK_END);
  rows = ftell(file) / (long)(size * sizeof(double));
  rewind(file);
  values = malloc(rows * size * sizeof(double));
  times = malloc(steps * sizeof(double));
  reference = malloc(steps * sizeof(double));
  if (!values || !times || !reference || rows < 1 || fread(values, sizeof(double), rows * size, file) != (size_t)(rows * size))
    return 2;
  fclose(file);
  ws = malloc(CALL(workspace_size)());
  if (!ws || CALL(init)(ws)) return 3;
  for (k = 0; k < steps; ++k) {
    double start;
    if (CALL(set_parameter)(ws, argv[2], argv[3], values + (k % rows) * size, (int)size)) return 4;
    start = now();
    status = CALL(step)(ws, q, 0.01, qd);
    times[k] = now() - start;
    if (status) break;
    start = now();
    sink += arithmetic(q[0], 1000);
    reference[k] = now() - start;
    for (j = 0; j < n; ++j) q[j] += 0.01 * qd[j];
  }
  steps = k < steps ? k : steps;
  qsort(times, steps, sizeof(double), by_value);
  qsort(reference, steps, sizeof(double), by_value);
  printf("%.3f %.3f %.3f %d %.3f %.3f %.3f\n", 1e6 * times[steps / 2], 1e6 * times[(long)(0.99 * (steps - 1))],
         1e6 * times[steps - 1], status, 1e6 * reference[steps / 2],
         1e6 * reference[(long)(0.99 * (steps - 1))], 1e6 * reference[steps - 1]);
  if (sink != sink) return 5; /* (keeps the arithmetic) */
  CALL(release)(ws);
  free(ws);
  free(values);
  free(times);
  free(reference);
  return 0;
}
