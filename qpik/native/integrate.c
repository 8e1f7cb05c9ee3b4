/* Robot.integrate's explicit Euler step q + dt·qd as a CPython extension function (see
   qpik/robot.py): integrate(q, qd, dt, n) returns the new array when q and qd are exactly
   ndarrays of n float64, C-contiguous, aligned and in native byte order, dt a float with
   0 < dt < inf and every result finite; else None, and the Python step checks the inputs
   and names what is wrong. One call, no Python between the checks and the arithmetic. The
   unit begins with Python.h, numpy's arrayobject.h and usual_array.c (compiled.python_extension). */

#include <math.h>

static PyObject* qpik_integrate(PyObject* module, PyObject* const* args, Py_ssize_t nargs) {
  npy_intp n, i;
  double dt;
  const double *q, *qd;
  double* out;
  PyObject* answer;
  (void)module;
  if (nargs != 4 || !PyLong_CheckExact(args[3])) {
    PyErr_SetString(PyExc_TypeError, "integrate takes (q, qd, dt, n)");
    return NULL;
  }
  n = (npy_intp)PyLong_AsSsize_t(args[3]);
  if (n < 0) return NULL;
  if (!qpik_usual_vector(args[0], n) || !qpik_usual_vector(args[1], n) || !PyFloat_CheckExact(args[2]))
    Py_RETURN_NONE;
  dt = PyFloat_AS_DOUBLE(args[2]);
  if (!(dt > 0.0 && dt < INFINITY)) Py_RETURN_NONE;
  answer = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
  if (!answer) return NULL;
  q = (const double*)PyArray_DATA((PyArrayObject*)args[0]);
  qd = (const double*)PyArray_DATA((PyArrayObject*)args[1]);
  out = (double*)PyArray_DATA((PyArrayObject*)answer);
  for (i = 0; i < n; ++i) {
    out[i] = q[i] + dt * qd[i];
    if (!isfinite(out[i])) {
      Py_DECREF(answer);
      Py_RETURN_NONE;
    }
  }
  return answer;
}

static PyMethodDef qpik_integrate_methods[] = {
    {"integrate", (PyCFunction)(void (*)(void))qpik_integrate, METH_FASTCALL,
     "integrate(q, qd, dt, n): q + dt*qd (see qpik/native/integrate.c)"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef qpik_integrate_module = {PyModuleDef_HEAD_INIT, "qpik_integrate", NULL, -1,
                                                   qpik_integrate_methods};

PyMODINIT_FUNC PyInit_qpik_integrate(void) {
  import_array();
  return PyModule_Create(&qpik_integrate_module);
}
