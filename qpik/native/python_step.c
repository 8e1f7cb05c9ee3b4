/* Controller.step's native step called from Python as a CPython extension function (see
   qpik/native_step.py, PythonStep): the input checks that need no Python (q an exact
   float64 ndarray of n values, C-contiguous, in native byte order; dt the float the
   problem last took; no other thread in the middle of a step), q written into the
   problem, the step run (qpik_step_run, above this file in the unit) and the answer
   returned as a new array, in one call that holds the GIL throughout (no other step can
   interleave with it). A ctypes call or a CasADi buffer's trigger costs more, and the
   Python between them more still, most of all when other work between steps has evicted
   it from the caches.

   qpik_python_step(block, token, q, dt) returns the new array of the answer when the step
   ran natively to the end (outcome = 1, 0), else None with outcome[1] = 0 when nothing was
   read (q or dt not of the fast kind, or the token taken: the Python step checks them and
   says what is wrong), or the step's status (q written, the problem evaluated) for the
   Python step to go on from. The unit begins with Python.h (native_step._python_module). */

/* what the call reads besides its arguments (laid out by native_step.PythonStep._Block) */
typedef struct {
  qpik_step* step;
  double* q;          /* the problem's q input */
  PyObject* answer;   /* the numpy array the step writes its answer into (kept alive by Python) */
  PyObject* ndarray;  /* numpy.ndarray */
  double* outcome;    /* 1 after a step that ran natively to the end, else 0; the status */
} qpik_python_block;

static PyObject* qpik_copy_name;

static PyObject* qpik_python_outcome(qpik_python_block* block, int status) {
  block->outcome[0] = 0.0;
  block->outcome[1] = status;
  Py_RETURN_NONE;
}

static PyObject* qpik_python_step(PyObject* module, PyObject* const* args, Py_ssize_t nargs) {
  qpik_python_block* block;
  Py_buffer view;
  double dt;
  int status;
  (void)module;
  if (nargs != 4) {
    PyErr_SetString(PyExc_TypeError, "qpik_python_step takes (block, token, q, dt)");
    return NULL;
  }
  block = (qpik_python_block*)PyLong_AsVoidPtr(args[0]);
  if (!block) return NULL;
  if (!PyList_CheckExact(args[1]) || PyList_GET_SIZE(args[1]) != 1) return qpik_python_outcome(block, 0);
  if ((PyObject*)Py_TYPE(args[2]) != block->ndarray || !PyFloat_CheckExact(args[3]))
    return qpik_python_outcome(block, 0);
  dt = PyFloat_AS_DOUBLE(args[3]);
  if (dt != block->step->dt[0]) return qpik_python_outcome(block, 0); /* (a new dt is checked in Python) */
  if (PyObject_GetBuffer(args[2], &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT)) {
    PyErr_Clear();
    return qpik_python_outcome(block, 0);
  }
  if (view.ndim != 1 || view.len != block->step->n * 8 || !view.format || strcmp(view.format, "d")) {
    PyBuffer_Release(&view);
    return qpik_python_outcome(block, 0);
  }
  memcpy(block->q, view.buf, (size_t)view.len);
  PyBuffer_Release(&view);
  status = qpik_step_run(block->step);
  if (status != QPIK_STEP_DONE) return qpik_python_outcome(block, status);
  block->outcome[0] = 1.0;
  block->outcome[1] = QPIK_STEP_DONE;
  return PyObject_CallMethodNoArgs(block->answer, qpik_copy_name);
}

static PyMethodDef qpik_python_methods[] = {
    {"step", (PyCFunction)(void (*)(void))qpik_python_step, METH_FASTCALL,
     "step(block, token, q, dt): the native step (see qpik/native/python_step.c)"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef qpik_python_module = {PyModuleDef_HEAD_INIT, "qpik_python_step", NULL, -1,
                                                qpik_python_methods};

PyMODINIT_FUNC PyInit_qpik_python_step(void) {
  qpik_copy_name = PyUnicode_InternFromString("copy");
  if (!qpik_copy_name) return NULL;
  return PyModule_Create(&qpik_python_module);
}
