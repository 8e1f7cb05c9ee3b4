/* What qpik's CPython extension functions read as it is (compiled.python_extension puts this
   before each one's source, after Python.h and numpy's arrayobject.h): whether x is exactly an
   ndarray of n float64, one-dimensional, C-contiguous, aligned and in native byte order. Any
   other input goes to the Python path, which converts and checks it. */
static int qpik_usual_vector(PyObject* x, npy_intp n) {
  PyArrayObject* array = (PyArrayObject*)x;
  return PyArray_CheckExact(x) && PyArray_NDIM(array) == 1 && PyArray_DIM(array, 0) == n &&
         PyArray_TYPE(array) == NPY_DOUBLE && PyArray_ISCARRAY_RO(array) && PyArray_ISNOTSWAPPED(array);
}
