/* What a value written to an exported parameter must be: the rule of each parameter is
   its plan's `kind` (qpik/standalone/checks.py reads it from the Python class that owns
   the parameter, numbered as here), the rule Python applies where the value is written.
   Compiled after the export's plan (qpik_parameter_plan, qpik_initial). */

#define QPIK_FINITE 0       /* Parametrized.set_parameter */
#define QPIK_NON_NEGATIVE 1 /* a weight, a distance, lm_damping: qpik._checks.non_negative */
#define QPIK_POSITIVE 2     /* qpik._checks.positive */
#define QPIK_GAIN 3         /* GainParameter: >= 0, or -1 for None (1/dt) */
#define QPIK_RIGID 4        /* a pose: qpik._checks.rigid_transform */
#define QPIK_FIXED 5        /* no setter in Python: only the value exported */

/* ||R R' - I||^2 + ||(T30, T31, T32, T33) - (0, 0, 0, 1)||^2 + [det R < 0] of the
   row-major 4x4 T (qpik._checks.rigidity_error): at most QPIK_RIGID_TOL2 when rigid */
static double qpik_rigidity(const double* T) {
  double error = 0.0, d, det;
  int i, j, k;
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j) {
      d = i == j ? -1.0 : 0.0;
      for (k = 0; k < 3; ++k) d += T[4 * i + k] * T[4 * j + k];
      error += d * d;
    }
  for (j = 0; j < 4; ++j) {
    d = T[12 + j] - (j == 3 ? 1.0 : 0.0);
    error += d * d;
  }
  det = T[0] * (T[5] * T[10] - T[6] * T[9]) - T[1] * (T[4] * T[10] - T[6] * T[8]) +
        T[2] * (T[4] * T[9] - T[5] * T[8]);
  return error + (det < 0.0 ? 1.0 : 0.0);
}

/* whether `value` (p->size numbers) may be written to the parameter p */
static int qpik_valid(const qpik_parameter_plan* p, const double* value) {
  int j;
  for (j = 0; j < p->size; ++j) {
    const double v = value[j];
    if (!isfinite(v)) return 0;
    if (p->kind == QPIK_NON_NEGATIVE && !(v >= 0.0)) return 0;
    if (p->kind == QPIK_POSITIVE && !(v > 0.0)) return 0;
    if (p->kind == QPIK_GAIN && !(v >= 0.0 || v == -1.0)) return 0;
    if (p->kind == QPIK_FIXED && v != qpik_initial[p->offset + j]) return 0;
  }
  return p->kind != QPIK_RIGID || (p->size == 16 && qpik_rigidity(value) <= QPIK_RIGID_TOL2);
}
