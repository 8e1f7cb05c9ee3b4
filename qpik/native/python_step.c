/* Controller.step's native step called from Python as a CPython extension function (see
   qpik/native_step.py, _python_call): the input checks that need no Python (q an exact
   float64 ndarray of n values, C-contiguous, aligned, in native byte order; dt the float
   the problem last took; no other thread in the middle of a step), q written into the
   problem, the step run (qpik_step_run, above this file in the unit) and the answer
   returned as a new array, in one call that holds the GIL throughout (no other step can
   interleave with it). A ctypes call or a CasADi buffer's trigger costs more, and the
   Python between them more still, most of all when other work between steps has evicted
   it from the caches; numpy's C API reads q and makes the answer's array without a
   method call.

   step(block, token, q, dt) returns the new array of the answer when the step ran
   natively to the end (outcome = 1, 0); None, writing nothing, when nothing was read (q or
   dt not of the fast kind, or the token taken: the Python step checks them and says what is
   wrong); or, when the step stopped for the Python step to go on from (q written, the
   problem evaluated), its status as an int, with the token taken from the list for the
   caller: no other thread's call can then write its own q over the problem before the
   Python step has read it, and the caller puts the token back when it is done. The unit
   begins with Python.h, numpy's arrayobject.h and usual_array.c (compiled.python_extension). */

/* what the call reads besides its arguments (laid out by native_step._PythonBlock) */
typedef struct {
  qpik_step* step;
  double* q;       /* the problem's q input */
  double* outcome; /* 1 after a step that ran natively to the end, else 0; the status */
} qpik_python_block;

/* a stopped step's status, the token taken for the Python step that goes on from it */
static PyObject* qpik_python_handed(qpik_python_block* block, PyObject* token, int status) {
  block->outcome[0] = 0.0;
  block->outcome[1] = status;
  if (PyList_SetSlice(token, 0, 1, NULL) < 0) return NULL;
  return PyLong_FromLong(status);
}

static PyObject* qpik_python_step(PyObject* module, PyObject* const* args, Py_ssize_t nargs) {
  qpik_python_block* block;
  PyObject* answer;
  npy_intp n;
  int status;
  (void)module;
  if (nargs != 4) {
    PyErr_SetString(PyExc_TypeError, "step takes (block, token, q, dt)");
    return NULL;
  }
  block = (qpik_python_block*)PyLong_AsVoidPtr(args[0]);
  if (!block) return NULL;
  n = block->step->n;
  if (!PyList_CheckExact(args[1]) || PyList_GET_SIZE(args[1]) != 1) Py_RETURN_NONE;
  if (!qpik_usual_vector(args[2], n) || !PyFloat_CheckExact(args[3])) Py_RETURN_NONE;
  /* a new dt is checked in Python */
  if (PyFloat_AS_DOUBLE(args[3]) != block->step->dt[0]) Py_RETURN_NONE;
  memcpy(block->q, PyArray_DATA((PyArrayObject*)args[2]), (size_t)n * sizeof(double));
  status = qpik_step_run(block->step);
  if (status != QPIK_STEP_DONE) return qpik_python_handed(block, args[1], status);
  answer = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
  if (!answer) return NULL;
  memcpy(PyArray_DATA((PyArrayObject*)answer), block->step->qd, (size_t)n * sizeof(double));
  block->outcome[0] = 1.0;
  block->outcome[1] = QPIK_STEP_DONE;
  return answer;
}

static PyMethodDef qpik_python_methods[] = {
    {"step", (PyCFunction)(void (*)(void))qpik_python_step, METH_FASTCALL,
     "step(block, token, q, dt): the native step (see qpik/native/python_step.c)"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef qpik_python_module = {PyModuleDef_HEAD_INIT, "qpik_python_step", NULL, -1,
                                                qpik_python_methods};

PyMODINIT_FUNC PyInit_qpik_python_step(void) {
  import_array();
  return PyModule_Create(&qpik_python_module);
}
