/* Steps an exported qpik controller (its header given with -include, its name as -DNAME)
   and counts the calls of malloc, calloc, realloc and free made during the steps: linked
   with -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free. Reads the joint count
   and q from the arguments: steps n q0 ... q(n-1). Prints the count and the last status. */
#include <stdio.h>
#include <stdlib.h>

#define CAT2(a, b) a##_##b
#define CAT(a, b) CAT2(a, b)
#define CALL(x) CAT(NAME, x)

void* __real_malloc(size_t size);
void* __real_calloc(size_t count, size_t size);
void* __real_realloc(void* p, size_t size);
void __real_free(void* p);
static long counted;
static int counting;
void* __wrap_malloc(size_t size) { counted += counting; return __real_malloc(size); }
void* __wrap_calloc(size_t count, size_t size) { counted += counting; return __real_calloc(count, size); }
void* __wrap_realloc(void* p, size_t size) { counted += counting; return __real_realloc(p, size); }
void __wrap_free(void* p) { counted += counting; __real_free(p); }

int main(int argc, char** argv) {
  long steps = argc > 2 ? atol(argv[1]) : 0, n = argc > 2 ? atol(argv[2]) : 0, k, j;
  double q[64], qd[64];
  int status = -1;
  CAT(NAME, workspace)* ws;
  if (n <= 0 || n > 64 || argc < 3 + n) return 2;
  for (j = 0; j < n; ++j) q[j] = atof(argv[3 + j]);
  ws = malloc(CALL(workspace_size)());
  if (!ws || CALL(init)(ws)) return 3;
  counting = 1;
  for (k = 0; k < steps; ++k) {
    status = CALL(step)(ws, q, 0.01, qd);
    if (status) break;
    for (j = 0; j < n; ++j) q[j] += 0.01 * qd[j];
  }
  counting = 0;
  CALL(release)(ws);
  free(ws);
  printf("%ld %d\n", counted, status);
  return 0;
}
