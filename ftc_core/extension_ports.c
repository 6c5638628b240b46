/* A robot extension's inputs and outputs (the first part of its fixed body; extension.c is the
 * second): the ports' shapes, each argument taken as float64 doubles without a copy where it
 * can be, checked (shape, numeric, finite unless the manifest says nonfinite_ok) with the
 * argument named in the error, and the caller's `out` checked and used. */#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

typedef int (*ftc_eval)(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,
                        int mem);

/* One input or output: rows x cols doubles, row-major; a column (cols == 1) is 1-D in Python. */
typedef struct {
  const char* name;
  npy_intp rows, cols;
  int finite;                  /* inputs: non-finite values are rejected */
} ftc_port;

typedef struct {
  const char* name;            /* the C name, <robot>_<function> */
  const char* doc;
  ftc_eval eval;
  int n_in, n_out;
  const ftc_port* in;
  const ftc_port* out;
} ftc_spec;

/* Batches at least this long run without the GIL (the work buffers live on the stack). */
#define FTC_NOGIL_COUNT 256

static int port_ndim(const ftc_port* p) { return p->cols == 1 ? 1 : 2; }
static int port_scalar(const ftc_port* p) { return p->rows == 1 && p->cols == 1; }
static npy_intp port_size(const ftc_port* p) { return p->rows * p->cols; }

/* dims of a port, after `lead` leading entries of dims (0 or 1, the batch axis). */
static int port_dims(const ftc_port* p, npy_intp* dims, int lead) {
  dims[lead] = p->rows;
  if (p->cols != 1) dims[lead + 1] = p->cols;
  return lead + port_ndim(p);
}

/* Python's repr of a shape tuple, "(5,)", "(3, 5)", "()"; with k_axis the first entry is 'k'. */
static void shape_text(char* buf, size_t size, const npy_intp* dims, int ndim, int k_axis) {
  size_t used = (size_t)snprintf(buf, size, "(");
  int i;
  for (i = 0; i < ndim && used < size; ++i) {
    if (i == 0 && k_axis)
      used += (size_t)snprintf(buf + used, size - used, "'k'");
    else
      used += (size_t)snprintf(buf + used, size - used, "%ld", (long)dims[i]);
    if (used < size && (i + 1 < ndim || ndim == 1))
      used += (size_t)snprintf(buf + used, size - used, ndim == 1 ? "," : ", ");
  }
  if (used < size) snprintf(buf + used, size - used, ")");
}

static PyObject* shape_error(const ftc_port* p, const npy_intp* got, int got_ndim, int batch) {
  npy_intp want[3];
  char want_text[64], got_text[96];
  int ndim = port_dims(p, want, batch);
  shape_text(want_text, sizeof want_text, want, ndim, batch);
  shape_text(got_text, sizeof got_text, got, got_ndim, 0);
  PyErr_Format(PyExc_ValueError, "argument '%s': expected shape %s, got %s", p->name, want_text,
               got_text);
  return NULL;
}

/* value as an aligned, C-contiguous float64 array (a new reference): in place when it is one. */
static PyArrayObject* as_doubles(PyObject* value, const char* name) {
  PyObject* arr;
  if (PyArray_CheckExact(value)) {
    PyArrayObject* a = (PyArrayObject*)value;
    if (PyArray_TYPE(a) == NPY_DOUBLE && PyArray_IS_C_CONTIGUOUS(a) && PyArray_ISALIGNED(a) &&
        PyArray_ISNOTSWAPPED(a)) {
      Py_INCREF(value);
      return a;
    }
  }
  arr = PyArray_FromAny(value, PyArray_DescrFromType(NPY_DOUBLE), 0, 0,
                        NPY_ARRAY_IN_ARRAY | NPY_ARRAY_FORCECAST, NULL);
  if (arr == NULL) {
    if (PyErr_ExceptionMatches(PyExc_TypeError) || PyErr_ExceptionMatches(PyExc_ValueError)) {
      PyErr_Clear();
      PyErr_Format(PyExc_ValueError, "argument '%s': not numeric", name);
    }
    return NULL;
  }
  return (PyArrayObject*)arr;
}

/* One input, ready for the C: its doubles, and how far apart consecutive points are. */
typedef struct {
  PyArrayObject* array;        /* owned; NULL when `value` holds a Python number */
  const double* data;
  double value;
  npy_intp stride;             /* 0: one point (or shared by a batch); else port_size */
} ftc_input;

/* A Python float, int or bool for a scalar input, without building an array. */
static int take_number(PyObject* obj, const ftc_port* p, ftc_input* in) {
  if (!port_scalar(p)) return 0;
  if (PyFloat_Check(obj)) {          /* float, numpy.float64 */
    in->value = PyFloat_AS_DOUBLE(obj);
  } else if (PyLong_Check(obj)) {
    in->value = PyLong_AsDouble(obj);
    if (in->value == -1.0 && PyErr_Occurred()) {
      PyErr_Clear();
      return 0;
    }
  } else {
    return 0;
  }
  in->array = NULL;
  in->data = &in->value;
  in->stride = 0;
  return 1;
}

/* One point: the manifest shape ((1,) or () for a scalar). */
static int take_single(PyObject* obj, const ftc_port* p, ftc_input* in) {
  npy_intp want[2];
  int ndim, nd, i, same;
  PyArrayObject* a;
  if (take_number(obj, p, in)) return 0;
  if ((a = as_doubles(obj, p->name)) == NULL) return -1;
  ndim = port_dims(p, want, 0);
  nd = PyArray_NDIM(a);
  same = nd == ndim || (nd == 0 && port_scalar(p));
  for (i = 0; same && i < nd; ++i) same = PyArray_DIMS(a)[i] == want[i];
  if (!same) {
    shape_error(p, PyArray_DIMS(a), nd, 0);
    Py_DECREF(a);
    return -1;
  }
  in->array = a;
  in->data = (const double*)PyArray_DATA(a);
  in->stride = 0;
  return 0;
}

/* A batch of `count` points, (count, *shape) ((count,) for a scalar), or one point shared by all. */
static int take_batch(PyObject* obj, const ftc_port* p, ftc_input* in, npy_intp count) {
  npy_intp want[3];
  const npy_intp* got;
  int ndim, nd, i, same;
  PyArrayObject* a;
  if (take_number(obj, p, in)) return 0;
  if ((a = as_doubles(obj, p->name)) == NULL) return -1;
  ndim = port_dims(p, want, 1);
  nd = PyArray_NDIM(a);
  got = PyArray_DIMS(a);
  in->stride = port_size(p);
  if (nd == ndim - 1 - port_scalar(p)) {          /* no batch axis: shared */
    same = 1;
    for (i = 0; i < nd; ++i) same = same && got[i] == want[i + 1];
    in->stride = 0;
  } else if (port_scalar(p) && nd == 1) {          /* (k,) for a scalar */
    same = 1;
  } else {
    same = nd == ndim;
    for (i = 1; same && i < nd; ++i) same = got[i] == want[i];
  }
  if (!same) {
    shape_error(p, got, nd, 1);
    Py_DECREF(a);
    return -1;
  }
  if (in->stride && got[0] != count) {
    PyErr_Format(PyExc_ValueError, "argument '%s': batch of %ld, expected %ld", p->name,
                 (long)got[0], (long)count);
    Py_DECREF(a);
    return -1;
  }
  in->array = a;
  in->data = (const double*)PyArray_DATA(a);
  return 0;
}

/* ValueError naming the first non-finite value of an input, at its index in the argument as
 * checked: (i,) / (i, j) for one point, (point, i) / (point, i, j) for a batch. */
static int check_finite(const ftc_port* p, const ftc_input* in, npy_intp count, int batch) {
  npy_intp size = port_size(p), total = in->stride ? count * size : size, flat, f, index[3];
  char where[96];
  int ndim = 0;
  const char* text;
  for (flat = 0; flat < total; ++flat)
    if (!isfinite(in->data[flat])) break;
  if (flat == total) return 0;
  if (batch) index[ndim++] = flat / size;
  f = flat % size;
  if (p->cols == 1) {
    index[ndim++] = f;
  } else {
    index[ndim++] = f / p->cols;
    index[ndim++] = f % p->cols;
  }
  shape_text(where, sizeof where, index, ndim, 0);
  text = isnan(in->data[flat]) ? "nan" : (in->data[flat] > 0 ? "inf" : "-inf");
  PyErr_Format(PyExc_ValueError, "argument '%s': non-finite value %s at index %s", p->name, text,
               where);
  return -1;
}

/* The caller's out: writeable C-contiguous float64 of exactly the output's shape, sharing no
 * memory with the inputs. */
static double* take_out(PyObject* obj, const ftc_port* p, npy_intp count, int batch, int which,
                        int several, const ftc_input* ins, const ftc_spec* spec) {
  npy_intp want[3];
  char label[32], want_text[64];
  int ndim = batch ? port_dims(p, want, 1) : port_dims(p, want, 0), same, i;
  PyArrayObject* a = (PyArrayObject*)obj;
  char *lo, *hi;
  if (batch) want[0] = count;
  if (several)
    snprintf(label, sizeof label, "out[%d]", which);
  else
    snprintf(label, sizeof label, "out");
  same = PyArray_Check(obj) && PyArray_TYPE(a) == NPY_DOUBLE && PyArray_IS_C_CONTIGUOUS(a) &&
         PyArray_ISALIGNED(a) && PyArray_ISWRITEABLE(a) && PyArray_ISNOTSWAPPED(a) &&
         PyArray_NDIM(a) == ndim;
  for (i = 0; same && i < ndim; ++i) same = PyArray_DIMS(a)[i] == want[i];
  if (!same) {
    shape_text(want_text, sizeof want_text, want, ndim, 0);
    PyErr_Format(PyExc_ValueError,
                 "argument '%s': expected a writeable C-contiguous float64 array of shape %s "
                 "(output '%s')", label, want_text, p->name);
    return NULL;
  }
  lo = (char*)PyArray_DATA(a);
  hi = lo + PyArray_NBYTES(a);
  for (i = 0; i < spec->n_in; ++i) {
    const char* a0 = (const char*)ins[i].data;
    const char* a1 = a0 + sizeof(double) * (size_t)(ins[i].stride ? count * ins[i].stride
                                                                  : port_size(&spec->in[i]));
    if (a0 < hi && lo < a1) {
      PyErr_Format(PyExc_ValueError, "argument '%s': shares memory with argument '%s'", label,
                   spec->in[i].name);
      return NULL;
    }
  }
  return (double*)lo;
}

